<?xml version="1.0"?>
<!-- Written by flightsim/models/design.py (python -m flightsim.models.design): edit the
     design sheet there, not this file. -->
<fdm_config name="aerosonde" version="2.0" release="BETA">
  <fileheader>
    <author>uavplan</author>
    <description>Aerosonde-class UAV, 2.9 m span, 11 kg, electric: Beard &amp; McLain's appendix E</description>
    <note>
    Sources of the figures:
    span, chord, area, mass, inertia, coefficients, CDp, e 0.9: Beard &amp; McLain, Small Unmanned Aircraft (Princeton UP 2012), appendix E, Aerosonde; the authors' revised Aerosonde parameters (byu-magicc/mavsim_public, mavsim_python/parameters/aerosonde_parameters.py).
    length 1.7 m (places the tail's ground contact only): design choice for this class (not a published aircraft).
    CL max 1.4: a clean wing's stall (Raymer ch. 12); Beard &amp; McLain's alpha0 0.47 rad blends only at CL 2.9, which no wing of this class reaches.
    motor power: Beard &amp; McLain's propulsion supplement (McLain): CT(J), CQ(J) fits, 20 in propeller: the motor's full-throttle balance at 25 m/s.
    propeller: Beard &amp; McLain's propulsion supplement (McLain): CT(J), CQ(J) fits, 20 in propeller.
    gear: design choice for this class (not a published aircraft): a tricycle gear for a runway take-off; its drag Raymer, landing-gear component drag: D/q per frontal area, wheel 0.25, round strut 0.30.
    elevator travel 30 deg: Beard and McLain's Cm_alpha -2.74 (a static margin of half the chord) asks -0.35 rad of elevator in a 45 deg turn at 25 m/s at 2000 m.
    Wing: span 2.8956 m, chord 0.18994 m, area 0.55 m^2, aspect
    ratio 15.2, Oswald e 0.9; mass 11 kg; the linear lift
    curve blended at CL 1.4, the blend peaking at CL 1.043
    (alpha 0.165 rad);
    CDp 0.043, the gear's D/q 0.0041 m^2; motor 1150 W
    at full throttle; propeller 0.508 m.
    </note>
  </fileheader>

  <metrics>
    <wingarea unit="M2">0.54999</wingarea>
    <wingspan unit="M">2.89560</wingspan>
    <chord unit="M">0.18994</chord>
    <location name="AERORP" unit="M"><x>0.5950</x><y>0.0000</y><z>0.0000</z></location>
    <location name="EYEPOINT" unit="M"><x>0.5950</x><y>0.0000</y><z>0.0500</z></location>
    <location name="VRP" unit="M"><x>0.5950</x><y>0.0000</y><z>0.0000</z></location>
  </metrics>

  <mass_balance>
    <ixx unit="KG*M2">0.82440</ixx>
    <iyy unit="KG*M2">1.13500</iyy>
    <izz unit="KG*M2">1.75900</izz>
    <ixz unit="KG*M2">0.12040</ixz>
    <emptywt unit="KG">11</emptywt>
    <location name="CG" unit="M"><x>0.5950</x><y>0.0000</y><z>0.0000</z></location>
  </mass_balance>

  <ground_reactions>
    <!-- A fixed tricycle gear: the main wheels just behind the CG, so the
         elevator lifts the nose at the rotation speed; the tail and the
         wing tips are structure that touches the ground only in a mishap. -->
    <contact type="BOGEY" name="NOSE">
      <location unit="M"><x>0.1450</x><y>0.0000</y><z>-0.2200</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.03</rolling_friction>
      <spring_coeff unit="N/M">719.2</spring_coeff>
      <damping_coeff unit="N/M/SEC">39.4</damping_coeff>
      <max_steer unit="DEG">20</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="BOGEY" name="LEFT_MAIN">
      <location unit="M"><x>0.6450</x><y>-0.2500</y><z>-0.2200</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.03</rolling_friction>
      <spring_coeff unit="N/M">3236.2</spring_coeff>
      <damping_coeff unit="N/M/SEC">177.2</damping_coeff>
      <max_steer unit="DEG">0</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="BOGEY" name="RIGHT_MAIN">
      <location unit="M"><x>0.6450</x><y>0.2500</y><z>-0.2200</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.03</rolling_friction>
      <spring_coeff unit="N/M">3236.2</spring_coeff>
      <damping_coeff unit="N/M/SEC">177.2</damping_coeff>
      <max_steer unit="DEG">0</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="STRUCTURE" name="TAIL">
      <location unit="M"><x>1.5895</x><y>0.0000</y><z>0.0000</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.03</rolling_friction>
      <spring_coeff unit="N/M">7191.5</spring_coeff>
      <damping_coeff unit="N/M/SEC">393.8</damping_coeff>
      <max_steer unit="DEG">0</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="STRUCTURE" name="LEFT_TIP">
      <location unit="M"><x>0.5950</x><y>-1.4478</y><z>0.0500</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.03</rolling_friction>
      <spring_coeff unit="N/M">7191.5</spring_coeff>
      <damping_coeff unit="N/M/SEC">393.8</damping_coeff>
      <max_steer unit="DEG">0</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
    <contact type="STRUCTURE" name="RIGHT_TIP">
      <location unit="M"><x>0.5950</x><y>1.4478</y><z>0.0500</z></location>
      <static_friction>0.8</static_friction>
      <dynamic_friction>0.5</dynamic_friction>
      <rolling_friction>0.03</rolling_friction>
      <spring_coeff unit="N/M">7191.5</spring_coeff>
      <damping_coeff unit="N/M/SEC">393.8</damping_coeff>
      <max_steer unit="DEG">0</max_steer>
      <brake_group>NONE</brake_group>
      <retractable>0</retractable>
    </contact>
  </ground_reactions>

  <propulsion>
    <!-- JSBSim's electric engine: shaft power = throttle x its power; at idle the
         propeller windmills. A pusher, as the Aerosonde's. -->
    <engine file="aerosonde_motor">
      <thruster file="aerosonde_prop">
        <location unit="M"><x>1.7000</x><y>0.0000</y><z>0.0000</z></location>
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
        <range><min>-0.52</min><max>0.52</max></range>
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
      <max>0.1650</max>
    </alphalimits>
    <!-- Coefficients (body moments about the CG, Beard & McLain's signs: +elevator
         trailing edge down, +aileron rolls right, +rudder yaws left):
    C_L_0: 0.23
    C_L_alpha: 5.61
    C_L_q: 7.95
    C_L_delta_e: 0.13
    C_D_delta_e: 0.0135
    C_m_0: 0.0135
    C_m_alpha: -2.74
    C_m_q: -38.21
    C_m_delta_e: -0.99
    C_Y_beta: -0.98
    C_Y_p: 0
    C_Y_r: 0
    C_Y_delta_a: 0.075
    C_Y_delta_r: 0.19
    C_ell_beta: -0.13
    C_ell_p: -0.51
    C_ell_r: 0.25
    C_ell_delta_a: 0.17
    C_ell_delta_r: 0.0024
    C_n_beta: 0.073
    C_n_p: 0.069
    C_n_r: -0.095
    C_n_delta_a: -0.011
    C_n_delta_r: -0.069
    -->
    <axis name="DRAG">
      <function name="aero/CD_alpha"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property>
        <table>
          <independentVar>aero/alpha-rad</independentVar>
          <tableData>
              -0.400    0.14449
              -0.390    0.13932
              -0.380    0.13430
              -0.370    0.12942
              -0.360    0.12469
              -0.350    0.12011
              -0.340    0.11567
              -0.330    0.11137
              -0.320    0.10723
              -0.310    0.10323
              -0.300    0.09937
              -0.290    0.09566
              -0.280    0.09210
              -0.270    0.08868
              -0.260    0.08541
              -0.250    0.08229
              -0.240    0.07931
              -0.230    0.07647
              -0.220    0.07379
              -0.210    0.07125
              -0.200    0.06885
              -0.190    0.06660
              -0.180    0.06450
              -0.170    0.06254
              -0.160    0.06073
              -0.150    0.05907
              -0.140    0.05755
              -0.130    0.05617
              -0.120    0.05495
              -0.110    0.05387
              -0.100    0.05293
              -0.090    0.05214
              -0.080    0.05150
              -0.070    0.05101
              -0.060    0.05065
              -0.050    0.05045
              -0.040    0.05039
              -0.030    0.05048
              -0.020    0.05071
              -0.010    0.05109
               0.000    0.05162
               0.010    0.05229
               0.020    0.05311
               0.030    0.05407
               0.040    0.05518
               0.050    0.05644
               0.060    0.05784
               0.070    0.05939
               0.080    0.06108
               0.090    0.06292
               0.100    0.06491
               0.110    0.06704
               0.120    0.06932
               0.130    0.07174
               0.140    0.07431
               0.150    0.07703
               0.160    0.07989
               0.170    0.08290
               0.180    0.08605
               0.190    0.08935
               0.200    0.09280
               0.210    0.09639
               0.220    0.10013
               0.230    0.10401
               0.240    0.10804
               0.250    0.11222
               0.260    0.11654
               0.270    0.12101
               0.280    0.12563
               0.290    0.13039
               0.300    0.13529
               0.310    0.14035
               0.320    0.14554
               0.330    0.15089
               0.340    0.15638
               0.350    0.16202
               0.360    0.16780
               0.370    0.17373
               0.380    0.17980
               0.390    0.18602
               0.400    0.19239
               0.410    0.19890
               0.420    0.20556
               0.430    0.21237
               0.440    0.21932
               0.450    0.22641
               0.460    0.23366
               0.470    0.24105
               0.480    0.24858
               0.490    0.25626
               0.500    0.26409
               0.510    0.27206
               0.520    0.28018
               0.530    0.28845
               0.540    0.29686
               0.550    0.30542
               0.560    0.31412
               0.570    0.32297
               0.580    0.33196
               0.590    0.34111
               0.600    0.35039
          </tableData>
        </table>
      </product></function>
      <function name="aero/CD_de"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><abs><property>fcs/elevator-pos-rad</property></abs><value>0.0135</value></product></function>
    </axis>
    <axis name="SIDE">
      <function name="aero/CY_beta"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>aero/beta-rad</property><value>-0.98</value></product></function>
      <function name="aero/CY_p"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>aero/bi2vel</property><property>velocities/p-aero-rad_sec</property><value>0</value></product></function>
      <function name="aero/CY_r"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>aero/bi2vel</property><property>velocities/r-aero-rad_sec</property><value>0</value></product></function>
      <function name="aero/CY_da"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>fcs/aileron-pos-rad</property><value>0.075</value></product></function>
      <function name="aero/CY_dr"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>fcs/rudder-pos-rad</property><value>0.19</value></product></function>
    </axis>
    <axis name="LIFT">
      <function name="aero/CL_alpha"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property>
        <table>
          <independentVar>aero/alpha-rad</independentVar>
          <tableData>
              -0.400   -0.27947
              -0.390   -0.26757
              -0.380   -0.25585
              -0.370   -0.24433
              -0.360   -0.23309
              -0.350   -0.22218
              -0.340   -0.21174
              -0.330   -0.20195
              -0.320   -0.19307
              -0.310   -0.18555
              -0.300   -0.18002
              -0.290   -0.17749
              -0.280   -0.17942
              -0.270   -0.18794
              -0.260   -0.20584
              -0.250   -0.23647
              -0.240   -0.28281
              -0.230   -0.34577
              -0.220   -0.42167
              -0.210   -0.50098
              -0.200   -0.57050
              -0.190   -0.61888
              -0.180   -0.64115
              -0.170   -0.63896
              -0.160   -0.61754
              -0.150   -0.58268
              -0.140   -0.53915
              -0.130   -0.49030
              -0.120   -0.43831
              -0.110   -0.38449
              -0.100   -0.32964
              -0.090   -0.27421
              -0.080   -0.21847
              -0.070   -0.16255
              -0.060   -0.10654
              -0.050   -0.05048
              -0.040    0.00560
              -0.030    0.06169
              -0.020    0.11779
              -0.010    0.17389
               0.000    0.22999
               0.010    0.28608
               0.020    0.34217
               0.030    0.39824
               0.040    0.45430
               0.050    0.51032
               0.060    0.56627
               0.070    0.62210
               0.080    0.67773
               0.090    0.73299
               0.100    0.78763
               0.110    0.84118
               0.120    0.89288
               0.130    0.94142
               0.140    0.98469
               0.150    1.01932
               0.160    1.04024
               0.170    1.04054
               0.180    1.01217
               0.190    0.94853
               0.200    0.84897
               0.210    0.72268
               0.220    0.58760
               0.230    0.46306
               0.240    0.36189
               0.250    0.28791
               0.260    0.23848
               0.270    0.20830
               0.280    0.19199
               0.290    0.18519
               0.300    0.18473
               0.310    0.18841
               0.320    0.19482
               0.330    0.20301
               0.340    0.21239
               0.350    0.22257
               0.360    0.23332
               0.370    0.24448
               0.380    0.25593
               0.390    0.26763
               0.400    0.27950
               0.410    0.29154
               0.420    0.30369
               0.430    0.31596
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
      <function name="aero/CL_q"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>aero/ci2vel</property><property>velocities/q-aero-rad_sec</property><value>7.95</value></product></function>
      <function name="aero/CL_de"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>fcs/elevator-pos-rad</property><value>0.13</value></product></function>
    </axis>
    <axis name="ROLL">
      <function name="aero/Cl_beta"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>aero/beta-rad</property><value>-0.13</value></product></function>
      <function name="aero/Cl_p"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>aero/bi2vel</property><property>velocities/p-aero-rad_sec</property><value>-0.51</value></product></function>
      <function name="aero/Cl_r"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>aero/bi2vel</property><property>velocities/r-aero-rad_sec</property><value>0.25</value></product></function>
      <function name="aero/Cl_da"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>fcs/aileron-pos-rad</property><value>0.17</value></product></function>
      <function name="aero/Cl_dr"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>fcs/rudder-pos-rad</property><value>0.0024</value></product></function>
    </axis>
    <axis name="PITCH">
      <function name="aero/Cm_0"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/cbarw-ft</property><value>0.0135</value></product></function>
      <function name="aero/Cm_alpha"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/cbarw-ft</property><property>aero/alpha-rad</property><value>-2.74</value></product></function>
      <function name="aero/Cm_q"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/cbarw-ft</property><property>aero/ci2vel</property><property>velocities/q-aero-rad_sec</property><value>-38.21</value></product></function>
      <function name="aero/Cm_de"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/cbarw-ft</property><property>fcs/elevator-pos-rad</property><value>-0.99</value></product></function>
    </axis>
    <axis name="YAW">
      <function name="aero/Cn_beta"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>aero/beta-rad</property><value>0.073</value></product></function>
      <function name="aero/Cn_p"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>aero/bi2vel</property><property>velocities/p-aero-rad_sec</property><value>0.069</value></product></function>
      <function name="aero/Cn_r"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>aero/bi2vel</property><property>velocities/r-aero-rad_sec</property><value>-0.095</value></product></function>
      <function name="aero/Cn_da"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>fcs/aileron-pos-rad</property><value>-0.011</value></product></function>
      <function name="aero/Cn_dr"><product><property>aero/qbar-psf</property><property>metrics/Sw-sqft</property><property>metrics/bw-ft</property><property>fcs/rudder-pos-rad</property><value>-0.069</value></product></function>
    </axis>
  </aerodynamics>
</fdm_config>
