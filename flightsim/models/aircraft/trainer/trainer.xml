<?xml version="1.0"?>
<!-- Written by flightsim/models/design.py (python -m flightsim.models.design): edit the
     design sheet there, not this file. -->
<fdm_config name="trainer" version="2.0" release="BETA">
  <fileheader>
    <author>uavplan</author>
    <description>2 m-span electric trainer, 3.5 kg, high wing, tricycle gear (about 20 m/s)</description>
    <note>
    Sources of the figures:
    span, chord, length, mass, power, propeller, tail, gear, rigging at 20 m/s: design choice for this class (not a published aircraft).
    CL0 0.36: a Clark-Y-like section's zero-lift angle (about -3.5 deg) with 1 deg of incidence, times the lift slope.
    CL max 1.3: a clean wing's stall (Raymer ch. 12).
    CDp 0.043: the Aerosonde's (the authors' revised Aerosonde parameters (byu-magicc/mavsim_public, mavsim_python/parameters/aerosonde_parameters.py)), a small airframe of the same build.
    lift slope, Oswald e: Raymer, Aircraft Design: A Conceptual Approach (AIAA), ch. 12.
    stability and control derivatives: Nelson, Flight Stability and Automatic Control (McGraw-Hill 1998), ch. 2, 3, 5.
    inertia: Raymer ch. 16 (after Roskam): radii of gyration, single-engine prop 0.25/0.38/0.39.
    propeller: Beard &amp; McLain's propulsion supplement (McLain): CT(J), CQ(J) fits, 20 in propeller, the same non-dimensional curves at 14 in.
    gear drag: Raymer, landing-gear component drag: D/q per frontal area, wheel 0.25, round strut 0.30.
    Wing: span 2 m, chord 0.3 m, area 0.6 m^2, aspect
    ratio 6.67, Oswald e 0.849; mass 3.5 kg; the linear lift
    curve blended at CL 1.3, the blend peaking at CL 0.972
    (alpha 0.140 rad);
    CDp 0.043, the gear's D/q 0.0019 m^2; motor 900 W
    at full throttle; propeller 0.356 m.
    </note>
  </fileheader>

  <metrics>
    <wingarea unit="M2">0.60000</wingarea>
    <wingspan unit="M">2.00000</wingspan>
    <chord unit="M">0.30000</chord>
    <location name="AERORP" unit="M"><x>0.5075</x><y>0.0000</y><z>0.0000</z></location>
    <location name="EYEPOINT" unit="M"><x>0.5075</x><y>0.0000</y><z>0.0500</z></location>
    <location name="VRP" unit="M"><x>0.5075</x><y>0.0000</y><z>0.0000</z></location>
  </metrics>

  <mass_balance>
    <ixx unit="KG*M2">0.21875</ixx>
    <iyy unit="KG*M2">0.26565</iyy>
    <izz unit="KG*M2">0.39602</izz>
    <ixz unit="KG*M2">0.00000</ixz>
    <emptywt unit="KG">3.5</emptywt>
    <location name="CG" unit="M"><x>0.5075</x><y>0.0000</y><z>0.0000</z></location>
  </mass_balance>

  <ground_reactions>
    <!-- A fixed tricycle gear: the main wheels just behind the CG, so the
         elevator lifts the nose at the rotation speed; the tail and the
         wing tips are structure that touches the ground only in a mishap. -->
    <contact type="BOGEY" name="NOSE">
      <location unit="M"><x>0.1575</x><y>0.0000</y><z>-0.1800</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.03</rolling_friction>
      <spring_coeff unit="N/M">286.0</spring_coeff>
      <damping_coeff unit="N/M/SEC">15.7</damping_coeff>
      <max_steer unit="DEG">20</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="BOGEY" name="LEFT_MAIN">
      <location unit="M"><x>0.5575</x><y>-0.2000</y><z>-0.1800</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.03</rolling_friction>
      <spring_coeff unit="N/M">1001.1</spring_coeff>
      <damping_coeff unit="N/M/SEC">54.8</damping_coeff>
      <max_steer unit="DEG">0</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="BOGEY" name="RIGHT_MAIN">
      <location unit="M"><x>0.5575</x><y>0.2000</y><z>-0.1800</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.03</rolling_friction>
      <spring_coeff unit="N/M">1001.1</spring_coeff>
      <damping_coeff unit="N/M/SEC">54.8</damping_coeff>
      <max_steer unit="DEG">0</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="STRUCTURE" name="TAIL">
      <location unit="M"><x>1.3558</x><y>0.0000</y><z>0.0000</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.03</rolling_friction>
      <spring_coeff unit="N/M">2288.2</spring_coeff>
      <damping_coeff unit="N/M/SEC">125.3</damping_coeff>
      <max_steer unit="DEG">0</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="STRUCTURE" name="LEFT_TIP">
      <location unit="M"><x>0.5075</x><y>-1.0000</y><z>0.0500</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.03</rolling_friction>
      <spring_coeff unit="N/M">2288.2</spring_coeff>
      <damping_coeff unit="N/M/SEC">125.3</damping_coeff>
      <max_steer unit="DEG">0</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="STRUCTURE" name="RIGHT_TIP">
      <location unit="M"><x>0.5075</x><y>1.0000</y><z>0.0500</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.03</rolling_friction>
      <spring_coeff unit="N/M">2288.2</spring_coeff>
      <damping_coeff unit="N/M/SEC">125.3</damping_coeff>
      <max_steer unit="DEG">0</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
  </ground_reactions>

  <propulsion>
    <!-- JSBSim's electric engine: shaft power = throttle x its power; at idle the
         propeller windmills. A tractor. -->
    <engine file="trainer_motor">
      <thruster file="trainer_prop">
        <location unit="M"><x>0.0000</x><y>0.0000</y><z>0.0000</z></location>
        <orient unit="DEG"><roll>0</roll><pitch>0</pitch><yaw>0</yaw></orient>
        <!-- sense 0: no reaction torque or gyroscopic moment. The inertia above is a
             trim device (prop_inertia_kg_m2), 15 times a real propeller's; its gyroscopic
             moment in a turn would be an artefact. -->
        <sense>0</sense>
      </thruster>
    </engine>
  </propulsion>

  <flight_control name="FCS">
    <!-- Each surface moves its command (plus trim) times its travel. -->
    <channel name="Pitch">
      <summer name="fcs/pitch-sum">
        <input>fcs/elevator-cmd-norm</input>
        <input>fcs/pitch-trim-cmd-norm</input>
        <clipto><min>-1</min><max>1</max></clipto>
      </summer>
      <aerosurface_scale name="fcs/pitch-scale">
        <input>fcs/pitch-sum</input>
        <range><min>-0.35</min><max>0.35</max></range>
        <output>fcs/elevator-pos-rad</output>
      </aerosurface_scale>
    </channel>
    <channel name="Roll">
      <summer name="fcs/roll-sum">
        <input>fcs/aileron-cmd-norm</input>
        <input>fcs/roll-trim-cmd-norm</input>
        <clipto><min>-1</min><max>1</max></clipto>
      </summer>
      <aerosurface_scale name="fcs/roll-scale">
        <input>fcs/roll-sum</input>
        <range><min>-0.35</min><max>0.35</max></range>
        <output>fcs/aileron-pos-rad</output>
      </aerosurface_scale>
    </channel>
    <channel name="Yaw">
      <summer name="fcs/yaw-sum">
        <input>fcs/rudder-cmd-norm</input>
        <input>fcs/yaw-trim-cmd-norm</input>
        <clipto><min>-1</min><max>1</max></clipto>
      </summer>
      <aerosurface_scale name="fcs/yaw-scale">
        <input>fcs/yaw-sum</input>
        <range><min>-0.52</min><max>0.52</max></range>
        <output>fcs/rudder-pos-rad</output>
      </aerosurface_scale>
    </channel>
  </flight_control>

  <aerodynamics>
    <!-- The angles of attack JSBSim's trim searches: up to the blended lift's peak,
         so a bracket's top end lifts more than the wing stalled beyond it. -->
    <alphalimits unit="RAD">
      <min>-0.2000</min>
      <max>0.1400</max>
    </alphalimits>
    <!-- Coefficients (body moments about the CG, Beard & McLain's signs: +elevator
         trailing edge down, +aileron rolls right, +rudder yaws left):
    C_L_0: 0.36
    C_L_alpha: 5.1048
    C_L_q: 4.401
    C_L_delta_e: 0.38832
    C_D_delta_e: 0
    C_m_0: -0.015181
    C_m_alpha: -0.61258
    C_m_q: -12.469
    C_m_delta_e: -1.1002
    C_Y_beta: -0.3306
    C_Y_p: 0
    C_Y_r: 0
    C_Y_delta_a: 0
    C_Y_delta_r: 0.1653
    C_ell_beta: -0.08103
    C_ell_p: -0.77915
    C_ell_r: 0.058373
    C_ell_delta_a: 0.35062
    C_ell_delta_r: 0.0099181
    C_n_beta: 0.14051
    C_n_p: -0.029186
    C_n_r: -0.11943
    C_n_delta_a: -0.02456
    C_n_delta_r: -0.070253
    -->
    <axis name="DRAG">
      <function name="aero/CD_alpha"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property>
        <table>
          <independentVar>aero/alpha-rad</independentVar>
          <tableData>
              -0.400    0.20534
              -0.390    0.19582
              -0.380    0.18661
              -0.370    0.17768
              -0.360    0.16905
              -0.350    0.16071
              -0.340    0.15267
              -0.330    0.14492
              -0.320    0.13746
              -0.310    0.13029
              -0.300    0.12342
              -0.290    0.11684
              -0.280    0.11055
              -0.270    0.10456
              -0.260    0.09886
              -0.250    0.09345
              -0.240    0.08834
              -0.230    0.08352
              -0.220    0.07899
              -0.210    0.07475
              -0.200    0.07081
              -0.190    0.06716
              -0.180    0.06381
              -0.170    0.06075
              -0.160    0.05798
              -0.150    0.05550
              -0.140    0.05332
              -0.130    0.05143
              -0.120    0.04983
              -0.110    0.04853
              -0.100    0.04752
              -0.090    0.04680
              -0.080    0.04638
              -0.070    0.04624
              -0.060    0.04641
              -0.050    0.04686
              -0.040    0.04761
              -0.030    0.04865
              -0.020    0.04998
              -0.010    0.05161
               0.000    0.05353
               0.010    0.05575
               0.020    0.05825
               0.030    0.06105
               0.040    0.06415
               0.050    0.06753
               0.060    0.07121
               0.070    0.07518
               0.080    0.07945
               0.090    0.08401
               0.100    0.08886
               0.110    0.09400
               0.120    0.09944
               0.130    0.10517
               0.140    0.11119
               0.150    0.11751
               0.160    0.12412
               0.170    0.13103
               0.180    0.13822
               0.190    0.14571
               0.200    0.15349
               0.210    0.16157
               0.220    0.16994
               0.230    0.17860
               0.240    0.18756
               0.250    0.19680
               0.260    0.20634
               0.270    0.21618
               0.280    0.22631
               0.290    0.23673
               0.300    0.24744
               0.310    0.25845
               0.320    0.26975
               0.330    0.28134
               0.340    0.29323
               0.350    0.30541
               0.360    0.31788
               0.370    0.33064
               0.380    0.34370
               0.390    0.35705
               0.400    0.37070
               0.410    0.38464
               0.420    0.39887
               0.430    0.41339
               0.440    0.42821
               0.450    0.44332
               0.460    0.45872
               0.470    0.47442
               0.480    0.49041
               0.490    0.50669
               0.500    0.52326
               0.510    0.54013
               0.520    0.55730
               0.530    0.57475
               0.540    0.59250
               0.550    0.61054
               0.560    0.62887
               0.570    0.64750
               0.580    0.66642
               0.590    0.68564
               0.600    0.70514
          </tableData>
        </table>
      </product></function>
      <function name="aero/CD_de"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><abs><property>fcs/elevator-pos-rad</property></abs><value>0</value></product></function>
    </axis>
    <axis name="SIDE">
      <function name="aero/CY_beta"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>aero/beta-rad</property><value>-0.3306</value></product></function>
      <function name="aero/CY_p"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>aero/bi2vel</property><property>velocities/p-aero-rad_sec</property><value>0</value></product></function>
      <function name="aero/CY_r"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>aero/bi2vel</property><property>velocities/r-aero-rad_sec</property><value>0</value></product></function>
      <function name="aero/CY_da"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>fcs/aileron-pos-rad</property><value>0</value></product></function>
      <function name="aero/CY_dr"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>fcs/rudder-pos-rad</property><value>0.1653</value></product></function>
    </axis>
    <axis name="LIFT">
      <function name="aero/CL_alpha"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property>
        <table>
          <independentVar>aero/alpha-rad</independentVar>
          <tableData>
              -0.400   -0.27938
              -0.390   -0.26742
              -0.380   -0.25561
              -0.370   -0.24395
              -0.360   -0.23247
              -0.350   -0.22120
              -0.340   -0.21018
              -0.330   -0.19944
              -0.320   -0.18907
              -0.310   -0.17918
              -0.300   -0.16992
              -0.290   -0.16153
              -0.280   -0.15438
              -0.270   -0.14901
              -0.260   -0.14623
              -0.250   -0.14717
              -0.240   -0.15335
              -0.230   -0.16659
              -0.220   -0.18858
              -0.210   -0.22002
              -0.200   -0.25917
              -0.190   -0.30072
              -0.180   -0.33653
              -0.170   -0.35874
              -0.160   -0.36314
              -0.150   -0.35020
              -0.140   -0.32334
              -0.130   -0.28672
              -0.120   -0.24386
              -0.110   -0.19727
              -0.100   -0.14856
              -0.090   -0.09869
              -0.080   -0.04819
              -0.070    0.00262
              -0.060    0.05359
              -0.050    0.10462
              -0.040    0.15569
              -0.030    0.20676
              -0.020    0.25782
              -0.010    0.30888
               0.000    0.35993
               0.010    0.41096
               0.020    0.46195
               0.030    0.51290
               0.040    0.56377
               0.050    0.61449
               0.060    0.66496
               0.070    0.71499
               0.080    0.76427
               0.090    0.81224
               0.100    0.85800
               0.110    0.90002
               0.120    0.93585
               0.130    0.96167
               0.140    0.97197
               0.150    0.95964
               0.160    0.91738
               0.170    0.84095
               0.180    0.73366
               0.190    0.60835
               0.200    0.48347
               0.210    0.37507
               0.220    0.29133
               0.230    0.23261
               0.240    0.19490
               0.250    0.17296
               0.260    0.16210
               0.270    0.15872
               0.280    0.16030
               0.290    0.16513
               0.300    0.17211
               0.310    0.18051
               0.320    0.18988
               0.330    0.19993
               0.340    0.21047
               0.350    0.22138
               0.360    0.23258
               0.370    0.24402
               0.380    0.25565
               0.390    0.26745
               0.400    0.27940
               0.410    0.29147
               0.420    0.30365
               0.430    0.31593
               0.440    0.32829
               0.450    0.34072
               0.460    0.35321
               0.470    0.36573
               0.480    0.37829
               0.490    0.39085
               0.500    0.40342
               0.510    0.41598
               0.520    0.42851
               0.530    0.44100
               0.540    0.45345
               0.550    0.46582
               0.560    0.47812
               0.570    0.49033
               0.580    0.50243
               0.590    0.51441
               0.600    0.52627
          </tableData>
        </table>
      </product></function>
      <function name="aero/CL_q"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>aero/ci2vel</property><property>velocities/q-aero-rad_sec</property><value>4.401</value></product></function>
      <function name="aero/CL_de"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>fcs/elevator-pos-rad</property><value>0.38832</value></product></function>
    </axis>
    <axis name="ROLL">
      <function name="aero/Cl_beta"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>aero/beta-rad</property><value>-0.08103</value></product></function>
      <function name="aero/Cl_p"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>aero/bi2vel</property><property>velocities/p-aero-rad_sec</property><value>-0.77915</value></product></function>
      <function name="aero/Cl_r"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>aero/bi2vel</property><property>velocities/r-aero-rad_sec</property><value>0.058373</value></product></function>
      <function name="aero/Cl_da"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>fcs/aileron-pos-rad</property><value>0.35062</value></product></function>
      <function name="aero/Cl_dr"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>fcs/rudder-pos-rad</property><value>0.0099181</value></product></function>
    </axis>
    <axis name="PITCH">
      <function name="aero/Cm_0"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/cbarw-ft</property><value>-0.015181</value></product></function>
      <function name="aero/Cm_alpha"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/cbarw-ft</property><property>aero/alpha-rad</property><value>-0.61258</value></product></function>
      <function name="aero/Cm_q"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/cbarw-ft</property><property>aero/ci2vel</property><property>velocities/q-aero-rad_sec</property><value>-12.469</value></product></function>
      <function name="aero/Cm_de"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/cbarw-ft</property><property>fcs/elevator-pos-rad</property><value>-1.1002</value></product></function>
    </axis>
    <axis name="YAW">
      <function name="aero/Cn_beta"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>aero/beta-rad</property><value>0.14051</value></product></function>
      <function name="aero/Cn_p"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>aero/bi2vel</property><property>velocities/p-aero-rad_sec</property><value>-0.029186</value></product></function>
      <function name="aero/Cn_r"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>aero/bi2vel</property><property>velocities/r-aero-rad_sec</property><value>-0.11943</value></product></function>
      <function name="aero/Cn_da"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>fcs/aileron-pos-rad</property><value>-0.02456</value></product></function>
      <function name="aero/Cn_dr"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>fcs/rudder-pos-rad</property><value>-0.070253</value></product></function>
    </axis>
  </aerodynamics>
</fdm_config>
