# Plan, check, export and fly mission scenarios with uavplan, as a CI gate (docs/ci.md):
# `uavplan batch SCENARIO... --validate` with a JUnit report and a step summary, compared
# with a baseline batch.json when one is given. The step fails (exit 1) when a plan is not
# flyable, a flight fails a limit, or a figure is worse than the baseline's.
name: uavplan validate
description: "Plan and fly uavplan mission scenarios in JSBSim: JUnit XML, a step summary and annotations"
inputs:
  scenarios:
    description: Scenario files (space-separated; globs are expanded by the shell)
    required: true
  baseline:
    description: A batch.json of an earlier run to compare with (empty for none)
    required: false
    default: ""
  update-baseline:
    description: "'true': write this run's batch.json to the baseline file instead of comparing"
    required: false
    default: "false"
  monte-carlo:
    description: Monte-Carlo flights per scenario (empty for none)
    required: false
    default: ""
  max-failure-rate:
    description: With monte-carlo, the highest upper confidence bound of the failure rate accepted
    required: false
    default: ""
  out:
    description: Output directory (plans, missions, flights, batch.json, junit.xml, summary.md)
    required: false
    default: uavplan-out
  python-version:
    description: Python to install uavplan with
    required: false
    default: "3.11"
  package:
    description: "What pip installs (empty, the default: the uavplan checkout this action belongs to)"
    required: false
    default: ""
outputs:
  junit:
    description: The JUnit XML report
    value: ${{ steps.run.outputs.junit }}
  summary:
    description: The markdown summary
    value: ${{ steps.run.outputs.summary }}
runs:
  using: composite
  steps:
    - uses: actions/setup-python@v5
      with:
        python-version: ${{ inputs.python-version }}
    # pip's downloads and numba's compiled kernels (numba compiles the planner's kernels on
    # first use, into NUMBA_CACHE_DIR), per uavplan version: the action's ref, or for an
    # action used from its own repository (uses: ./...), the commit; an older entry is
    # restored and numba recompiles only what changed.
    - uses: actions/cache@v4
      with:
        path: |
          ~/.cache/pip
          ${{ runner.temp }}/numba-cache
        key: uavplan-${{ runner.os }}-py${{ inputs.python-version }}-${{ github.action_ref || github.sha }}
        restore-keys: uavplan-${{ runner.os }}-py${{ inputs.python-version }}-
    - name: Install uavplan
      shell: bash
      env:
        PACKAGE: ${{ inputs.package }}
      run: |
        python -m pip install --upgrade pip
        python -m pip install "${PACKAGE:-$GITHUB_ACTION_PATH/../../..}"
    - name: Plan and fly
      id: run
      shell: bash
      env:
        NUMBA_CACHE_DIR: ${{ runner.temp }}/numba-cache
        SCENARIOS: ${{ inputs.scenarios }}
        BASELINE: ${{ inputs.baseline }}
        UPDATE_BASELINE: ${{ inputs.update-baseline }}
        MONTE_CARLO: ${{ inputs.monte-carlo }}
        MAX_FAILURE_RATE: ${{ inputs.max-failure-rate }}
        OUT: ${{ inputs.out }}
      run: |
        args=()
        if [ -n "$BASELINE" ]; then args+=(--baseline "$BASELINE"); fi
        if [ "$UPDATE_BASELINE" = "true" ]; then args+=(--update-baseline); fi
        if [ -n "$MONTE_CARLO" ]; then args+=(--monte-carlo "$MONTE_CARLO"); fi
        if [ -n "$MAX_FAILURE_RATE" ]; then args+=(--max-failure-rate "$MAX_FAILURE_RATE"); fi
        mkdir -p "$OUT"
        echo "junit=$OUT/junit.xml" >> "$GITHUB_OUTPUT"
        echo "summary=$OUT/summary.md" >> "$GITHUB_OUTPUT"
        status=0
        # shellcheck disable=SC2086  # the scenarios are a word list, globs expanded here
        uavplan batch $SCENARIOS --validate --quiet --out "$OUT" \
          --junit "$OUT/junit.xml" --summary "$OUT/summary.md" "${args[@]}" || status=$?
        if [ -f "$OUT/summary.md" ]; then cat "$OUT/summary.md" >> "$GITHUB_STEP_SUMMARY"; fi
        exit "$status"
