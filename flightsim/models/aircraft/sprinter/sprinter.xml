<?xml version="1.0"?>
<!-- Written by flightsim/models/design.py (python -m flightsim.models.design): edit the
     design sheet there, not this file. -->
<fdm_config name="sprinter" version="2.0" release="BETA">
  <fileheader>
    <author>uavplan</author>
    <description>Fast electric UAV, 2.6 m span, 16 kg, 4.5 kW (35 to 45 m/s)</description>
    <note>
    Sources of the figures:
    span, chord, length, mass, power, propeller, tail, gear, rigging at 40 m/s: design choice for this class (not a published aircraft).
    CL0 0.20: a low-camber section (zero-lift angle about -2 deg) at 0 deg incidence, times the lift slope.
    CL max 1.35: a clean wing's stall (Raymer ch. 12).
    CDp 0.043: the Aerosonde's (the authors' revised Aerosonde parameters (byu-magicc/mavsim_public, mavsim_python/parameters/aerosonde_parameters.py)), a small airframe of the same build.
    lift slope, Oswald e: Raymer, Aircraft Design: A Conceptual Approach (AIAA), ch. 12.
    stability and control derivatives: Nelson, Flight Stability and Automatic Control (McGraw-Hill 1998), ch. 2, 3, 5.
    inertia: Raymer ch. 16 (after Roskam): radii of gyration, single-engine prop 0.25/0.38/0.39.
    propeller: Beard &amp; McLain's propulsion supplement (McLain): CT(J), CQ(J) fits, 20 in propeller, the same non-dimensional curves at 18 in.
    gear drag: Raymer, landing-gear component drag: D/q per frontal area, wheel 0.25, round strut 0.30.
    Wing: span 2.6 m, chord 0.26 m, area 0.676 m^2, aspect
    ratio 10, Oswald e 0.757; mass 16 kg; the linear lift
    curve blended at CL 1.35, the blend peaking at CL 0.997
    (alpha 0.162 rad);
    CDp 0.043, the gear's D/q 0.0046 m^2; motor 4500 W
    at full throttle; propeller 0.457 m.
    </note>
  </fileheader>

  <metrics>
    <wingarea unit="M2">0.67600</wingarea>
    <wingspan unit="M">2.60000</wingspan>
    <chord unit="M">0.26000</chord>
    <location name="AERORP" unit="M"><x>0.6650</x><y>0.0000</y><z>0.0000</z></location>
    <location name="EYEPOINT" unit="M"><x>0.6650</x><y>0.0000</y><z>0.0500</z></location>
    <location name="VRP" unit="M"><x>0.6650</x><y>0.0000</y><z>0.0000</z></location>
  </metrics>

  <mass_balance>
    <ixx unit="KG*M2">1.69000</ixx>
    <iyy unit="KG*M2">2.08514</iyy>
    <izz unit="KG*M2">3.08003</izz>
    <ixz unit="KG*M2">0.00000</ixz>
    <emptywt unit="KG">16</emptywt>
    <location name="CG" unit="M"><x>0.6650</x><y>0.0000</y><z>0.0000</z></location>
  </mass_balance>

  <ground_reactions>
    <!-- A fixed tricycle gear: the main wheels just behind the CG, so the
         elevator lifts the nose at the rotation speed; the tail and the
         wing tips are structure that touches the ground only in a mishap. -->
    <contact type="BOGEY" name="NOSE">
      <location unit="M"><x>0.1650</x><y>0.0000</y><z>-0.2500</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.03</rolling_friction>
      <spring_coeff unit="N/M">1120.8</spring_coeff>
      <damping_coeff unit="N/M/SEC">61.4</damping_coeff>
      <max_steer unit="DEG">20</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="BOGEY" name="LEFT_MAIN">
      <location unit="M"><x>0.7250</x><y>-0.3000</y><z>-0.2500</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.03</rolling_friction>
      <spring_coeff unit="N/M">4669.8</spring_coeff>
      <damping_coeff unit="N/M/SEC">255.7</damping_coeff>
      <max_steer unit="DEG">0</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="BOGEY" name="RIGHT_MAIN">
      <location unit="M"><x>0.7250</x><y>0.3000</y><z>-0.2500</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.03</rolling_friction>
      <spring_coeff unit="N/M">4669.8</spring_coeff>
      <damping_coeff unit="N/M/SEC">255.7</damping_coeff>
      <max_steer unit="DEG">0</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="STRUCTURE" name="TAIL">
      <location unit="M"><x>1.7765</x><y>0.0000</y><z>0.0000</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.03</rolling_friction>
      <spring_coeff unit="N/M">10460.4</spring_coeff>
      <damping_coeff unit="N/M/SEC">572.7</damping_coeff>
      <max_steer unit="DEG">0</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="STRUCTURE" name="LEFT_TIP">
      <location unit="M"><x>0.6650</x><y>-1.3000</y><z>0.0500</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.03</rolling_friction>
      <spring_coeff unit="N/M">10460.4</spring_coeff>
      <damping_coeff unit="N/M/SEC">572.7</damping_coeff>
      <max_steer unit="DEG">0</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="STRUCTURE" name="RIGHT_TIP">
      <location unit="M"><x>0.6650</x><y>1.3000</y><z>0.0500</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.03</rolling_friction>
      <spring_coeff unit="N/M">10460.4</spring_coeff>
      <damping_coeff unit="N/M/SEC">572.7</damping_coeff>
      <max_steer unit="DEG">0</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
  </ground_reactions>

  <propulsion>
    <!-- JSBSim's electric engine: shaft power = throttle x its power; at idle the
         propeller windmills. A tractor. -->
    <engine file="sprinter_motor">
      <thruster file="sprinter_prop">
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
      <max>0.1620</max>
    </alphalimits>
    <!-- Coefficients (body moments about the CG, Beard & McLain's signs: +elevator
         trailing edge down, +aileron rolls right, +rudder yaws left):
    C_L_0: 0.2
    C_L_alpha: 5.6381
    C_L_q: 5.5757
    C_L_delta_e: 0.36242
    C_D_delta_e: 0
    C_m_0: 0.0036847
    C_m_alpha: -0.56381
    C_m_q: -21.445
    C_m_delta_e: -1.3939
    C_Y_beta: -0.32604
    C_Y_p: 0
    C_Y_r: 0
    C_Y_delta_a: 0
    C_Y_delta_r: 0.16302
    C_ell_beta: -0.063761
    C_ell_p: -0.8585
    C_ell_r: 0.059212
    C_ell_delta_a: 0.38632
    C_ell_delta_r: 0.009405
    C_n_beta: 0.1254
    C_n_p: -0.029606
    C_n_r: -0.096461
    C_n_delta_a: -0.02745
    C_n_delta_r: -0.0627
    -->
    <axis name="DRAG">
      <function name="aero/CD_alpha"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property>
        <table>
          <independentVar>aero/alpha-rad</independentVar>
          <tableData>
              -0.400    0.22752
              -0.390    0.21790
              -0.380    0.20855
              -0.370    0.19947
              -0.360    0.19066
              -0.350    0.18211
              -0.340    0.17383
              -0.330    0.16582
              -0.320    0.15808
              -0.310    0.15060
              -0.300    0.14339
              -0.290    0.13645
              -0.280    0.12978
              -0.270    0.12337
              -0.260    0.11723
              -0.250    0.11136
              -0.240    0.10576
              -0.230    0.10042
              -0.220    0.09535
              -0.210    0.09055
              -0.200    0.08601
              -0.190    0.08175
              -0.180    0.07775
              -0.170    0.07401
              -0.160    0.07055
              -0.150    0.06735
              -0.140    0.06442
              -0.130    0.06176
              -0.120    0.05937
              -0.110    0.05724
              -0.100    0.05538
              -0.090    0.05379
              -0.080    0.05246
              -0.070    0.05141
              -0.060    0.05062
              -0.050    0.05009
              -0.040    0.04984
              -0.030    0.04985
              -0.020    0.05013
              -0.010    0.05068
               0.000    0.05149
               0.010    0.05258
               0.020    0.05393
               0.030    0.05554
               0.040    0.05743
               0.050    0.05958
               0.060    0.06200
               0.070    0.06469
               0.080    0.06764
               0.090    0.07087
               0.100    0.07436
               0.110    0.07811
               0.120    0.08214
               0.130    0.08643
               0.140    0.09099
               0.150    0.09582
               0.160    0.10091
               0.170    0.10627
               0.180    0.11190
               0.190    0.11780
               0.200    0.12396
               0.210    0.13040
               0.220    0.13710
               0.230    0.14406
               0.240    0.15130
               0.250    0.15880
               0.260    0.16657
               0.270    0.17460
               0.280    0.18291
               0.290    0.19148
               0.300    0.20032
               0.310    0.20943
               0.320    0.21880
               0.330    0.22844
               0.340    0.23835
               0.350    0.24853
               0.360    0.25897
               0.370    0.26968
               0.380    0.28066
               0.390    0.29191
               0.400    0.30342
               0.410    0.31520
               0.420    0.32725
               0.430    0.33957
               0.440    0.35215
               0.450    0.36500
               0.460    0.37812
               0.470    0.39151
               0.480    0.40516
               0.490    0.41908
               0.500    0.43327
               0.510    0.44773
               0.520    0.46245
               0.530    0.47744
               0.540    0.49270
               0.550    0.50823
               0.560    0.52402
               0.570    0.54008
               0.580    0.55641
               0.590    0.57300
               0.600    0.58987
          </tableData>
        </table>
      </product></function>
      <function name="aero/CD_de"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><abs><property>fcs/elevator-pos-rad</property></abs><value>0</value></product></function>
    </axis>
    <axis name="SIDE">
      <function name="aero/CY_beta"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>aero/beta-rad</property><value>-0.32604</value></product></function>
      <function name="aero/CY_p"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>aero/bi2vel</property><property>velocities/p-aero-rad_sec</property><value>0</value></product></function>
      <function name="aero/CY_r"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>aero/bi2vel</property><property>velocities/r-aero-rad_sec</property><value>0</value></product></function>
      <function name="aero/CY_da"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>fcs/aileron-pos-rad</property><value>0</value></product></function>
      <function name="aero/CY_dr"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>fcs/rudder-pos-rad</property><value>0.16302</value></product></function>
    </axis>
    <axis name="LIFT">
      <function name="aero/CL_alpha"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property>
        <table>
          <independentVar>aero/alpha-rad</independentVar>
          <tableData>
              -0.400   -0.27945
              -0.390   -0.26754
              -0.380   -0.25579
              -0.370   -0.24424
              -0.360   -0.23294
              -0.350   -0.22195
              -0.340   -0.21137
              -0.330   -0.20135
              -0.320   -0.19213
              -0.310   -0.18405
              -0.300   -0.17766
              -0.290   -0.17380
              -0.280   -0.17371
              -0.270   -0.17923
              -0.260   -0.19289
              -0.250   -0.21788
              -0.240   -0.25757
              -0.230   -0.31416
              -0.220   -0.38636
              -0.210   -0.46723
              -0.200   -0.54453
              -0.190   -0.60512
              -0.180   -0.64063
              -0.170   -0.64989
              -0.160   -0.63697
              -0.150   -0.60778
              -0.140   -0.56773
              -0.130   -0.52088
              -0.120   -0.46994
              -0.110   -0.41662
              -0.100   -0.36192
              -0.090   -0.30646
              -0.080   -0.25057
              -0.070   -0.19444
              -0.060   -0.13819
              -0.050   -0.08187
              -0.040   -0.02552
              -0.030    0.03085
              -0.020    0.08723
              -0.010    0.14361
               0.000    0.19999
               0.010    0.25636
               0.020    0.31273
               0.030    0.36908
               0.040    0.42541
               0.050    0.48169
               0.060    0.53789
               0.070    0.59395
               0.080    0.64976
               0.090    0.70512
               0.100    0.75972
               0.110    0.81301
               0.120    0.86403
               0.130    0.91122
               0.140    0.95204
               0.150    0.98255
               0.160    0.99702
               0.170    0.98802
               0.180    0.94793
               0.190    0.87225
               0.200    0.76431
               0.210    0.63730
               0.220    0.51024
               0.230    0.39972
               0.240    0.31423
               0.250    0.25427
               0.260    0.21578
               0.270    0.19344
               0.280    0.18245
               0.290    0.17914
               0.300    0.18092
               0.310    0.18603
               0.320    0.19333
               0.330    0.20208
               0.340    0.21181
               0.350    0.22222
               0.360    0.23310
               0.370    0.24434
               0.380    0.25585
               0.390    0.26757
               0.400    0.27947
               0.410    0.29152
               0.420    0.30368
               0.430    0.31595
               0.440    0.32831
               0.450    0.34073
               0.460    0.35321
               0.470    0.36574
               0.480    0.37829
               0.490    0.39086
               0.500    0.40342
               0.510    0.41598
               0.520    0.42851
               0.530    0.44101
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
      <function name="aero/CL_q"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>aero/ci2vel</property><property>velocities/q-aero-rad_sec</property><value>5.5757</value></product></function>
      <function name="aero/CL_de"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>fcs/elevator-pos-rad</property><value>0.36242</value></product></function>
    </axis>
    <axis name="ROLL">
      <function name="aero/Cl_beta"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>aero/beta-rad</property><value>-0.063761</value></product></function>
      <function name="aero/Cl_p"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>aero/bi2vel</property><property>velocities/p-aero-rad_sec</property><value>-0.8585</value></product></function>
      <function name="aero/Cl_r"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>aero/bi2vel</property><property>velocities/r-aero-rad_sec</property><value>0.059212</value></product></function>
      <function name="aero/Cl_da"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>fcs/aileron-pos-rad</property><value>0.38632</value></product></function>
      <function name="aero/Cl_dr"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>fcs/rudder-pos-rad</property><value>0.009405</value></product></function>
    </axis>
    <axis name="PITCH">
      <function name="aero/Cm_0"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/cbarw-ft</property><value>0.0036847</value></product></function>
      <function name="aero/Cm_alpha"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/cbarw-ft</property><property>aero/alpha-rad</property><value>-0.56381</value></product></function>
      <function name="aero/Cm_q"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/cbarw-ft</property><property>aero/ci2vel</property><property>velocities/q-aero-rad_sec</property><value>-21.445</value></product></function>
      <function name="aero/Cm_de"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/cbarw-ft</property><property>fcs/elevator-pos-rad</property><value>-1.3939</value></product></function>
    </axis>
    <axis name="YAW">
      <function name="aero/Cn_beta"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>aero/beta-rad</property><value>0.1254</value></product></function>
      <function name="aero/Cn_p"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>aero/bi2vel</property><property>velocities/p-aero-rad_sec</property><value>-0.029606</value></product></function>
      <function name="aero/Cn_r"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>aero/bi2vel</property><property>velocities/r-aero-rad_sec</property><value>-0.096461</value></product></function>
      <function name="aero/Cn_da"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>fcs/aileron-pos-rad</property><value>-0.02745</value></product></function>
      <function name="aero/Cn_dr"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>fcs/rudder-pos-rad</property><value>-0.0627</value></product></function>
    </axis>
  </aerodynamics>
</fdm_config>
