# Validate the mission scenarios on a pull request that changes them (docs/ci.md): plan, check,
# export and fly each one in JSBSim, compare with the committed baseline, publish the JUnit
# report and the outputs. Copy it into your repository's .github/workflows/ and change the
# scenarios and the baseline's path.
name: validate missions

on:
  pull_request:
    paths: ["missions/**"]
  workflow_dispatch:

permissions:
  contents: read

jobs:
  validate:
    runs-on: ubuntu-latest
    timeout-minutes: 60
    steps:
      - uses: actions/checkout@v4
      - name: Plan and fly the missions
        id: uavplan
        uses: ./.github/actions/uavplan-validate
        with:
          scenarios: missions/paper.yaml
          # Compared with the committed baseline when there is one (make it with
          # `uavplan batch ... --validate --baseline missions/baseline.json --update-baseline`).
          baseline: ${{ hashFiles('missions/baseline.json') != '' && 'missions/baseline.json' || '' }}
          monte-carlo: "20"
          max-failure-rate: "0.2"
      - name: Keep the plans, missions and flights
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: uavplan-out
          path: uavplan-out/
