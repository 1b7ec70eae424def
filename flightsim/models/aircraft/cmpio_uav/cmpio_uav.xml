<?xml version="1.0"?>
<!--
  cmpio_uav: a generic 25 kg, 3 m span electric fixed-wing UAV for 40-60 m/s at 4-5.5 km MSL.
  Written for cmpio (not derived from any other JSBSim, ArduPilot or PX4 model).

  Geometry (conventional layout, high-aspect-ratio wing, tractor propeller, inverted-V-free tail):
    wing: span b = 3.0 m, mean chord c = 0.30 m, area S = 0.90 m2, aspect ratio 10, wing loading 27.8 kg/m2;
    fuselage 2.0 m; horizontal tail 0.18 m2 at 1.2 m behind the CG (volume 0.8); fin 0.10 m2 at 1.2 m
    (volume 0.044).
  Mass: 25 kg all-up (airframe 9, motor + ESC 2, batteries 10, payload 4), CG at 0.90 m aft of the nose.
    Inertias from the normalised radii of gyration of Roskam (Airplane Design Part V, Table 10.1:
    Rx ~0.25, Ry ~0.38, Rz ~0.39 for single-engine propeller aircraft), reduced by about 40 % because
    batteries and payload (56 % of the mass) sit in the fuselage near the CG:
    Ixx = 2.0, Iyy = 2.5, Izz = 4.0, Ixz = 0.1 kg m2.
  Engine: 6 kW electric motor (engine/cmpio_motor_6kw.xml), fixed-pitch 22 in propeller
    (engine/cmpio_prop_22in.xml).

  Aerodynamic coefficients: generic textbook values for this layout, not wind-tunnel data.
    Lift: CL0 = 0.25 (cambered section plus 2 deg incidence), CLalpha = 5.2 /rad (Helmbold/DATCOM lift
      slope of an AR 10 wing, 2 pi A / (2 + sqrt(A^2 + 4)) = 5.15, plus fuselage and tail), stall
      at 13-14 deg with CLmax = 1.38, gentle post-stall drop (Anderson, "Fundamentals of Aerodynamics", ch. 4-5).
    Drag: CD = CD0 + CL^2 / (pi e A) with CD0 = 0.035 (fuselage, tail and exposed payload of a small UAV;
      Gundlach 2012, ch. 6, gives 0.025-0.045) and Oswald e = 0.8 (Raymer, "Aircraft Design", eq. 12.48);
      tabulated over alpha, with separated-flow drag added beyond stall.
    Pitch: Cmalpha = -0.78 /rad (static margin 15 % of c), Cmq = -12, Cmalphadot = -4,
      Cmde = -1.2 /rad, Cm0 = 0.04 chosen so the trim elevator is within +-3 deg over 40-60 m/s
      (tail-volume estimates after Etkin and Reid, "Dynamics of Flight", 3rd ed., sec. 2.3 and 5.7; the
      magnitudes match the small-UAV parameter sets of Beard and McLain, "Small Unmanned Aircraft", 2012, app. E).
    Lateral-directional: CYbeta = -0.40, CYdr = 0.15, Clbeta = -0.08 (about 3 deg dihedral), Clp = -0.50,
      Clr = 0.15, Clda = 0.15, Cldr = 0.005, Cnbeta = 0.08, Cnp = -0.04, Cnr = -0.12, Cnda = -0.01
      (adverse yaw), Cndr = -0.06 (Etkin and Reid, sec. 5.8-5.10 strip-theory and tail-arm estimates;
      Roskam, "Airplane Flight Dynamics", Part I, ch. 10).
  Control ranges: elevator +-20 deg, ailerons +-20 deg, rudder +-25 deg (systems/cmpio_uav_fcs.xml).
  Released airborne; the structural contact points exist only because JSBSim requires them.
-->
<fdm_config name="cmpio_uav" version="2.0" release="ALPHA">
  <fileheader>
    <author>cmpio flight-simulation team</author>
    <filecreationdate>2026-12-12</filecreationdate>
    <version>1.0</version>
    <description>Generic 25 kg, 3 m span electric fixed-wing UAV (40-60 m/s class)</description>
    <license licenseName="LGPL-2.1" licenseURL="https://www.gnu.org/licenses/old-licenses/lgpl-2.1.html"/>
  </fileheader>

  <metrics>
    <wingarea unit="M2"> 0.90 </wingarea>
    <wingspan unit="M"> 3.0 </wingspan>
    <chord unit="M"> 0.30 </chord>
    <htailarea unit="M2"> 0.18 </htailarea>
    <htailarm unit="M"> 1.2 </htailarm>
    <vtailarea unit="M2"> 0.10 </vtailarea>
    <vtailarm unit="M"> 1.2 </vtailarm>
    <location name="AERORP" unit="M"> <x> 0.90 </x> <y> 0.0 </y> <z> 0.0 </z> </location>
    <location name="EYEPOINT" unit="M"> <x> 0.20 </x> <y> 0.0 </y> <z> 0.05 </z> </location>
    <location name="VRP" unit="M"> <x> 0.0 </x> <y> 0.0 </y> <z> 0.0 </z> </location>
  </metrics>

  <mass_balance>
    <ixx unit="KG*M2"> 2.0 </ixx>
    <iyy unit="KG*M2"> 2.5 </iyy>
    <izz unit="KG*M2"> 4.0 </izz>
    <ixz unit="KG*M2"> 0.1 </ixz>
    <emptywt unit="KG"> 25.0 </emptywt>
    <location name="CG" unit="M"> <x> 0.90 </x> <y> 0.0 </y> <z> 0.0 </z> </location>
  </mass_balance>

  <!-- JSBSim requires contact points. cmpio keeps JSBSim's own terrain far below the flight (sea level)
       and detects terrain contact against the scenario's terrain, so these only stop a free fall. -->
  <ground_reactions>
    <contact type="STRUCTURE" name="NOSE">
      <location unit="M"> <x> 0.10 </x> <y> 0.0 </y> <z> -0.15 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 5000 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 500 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="TAIL">
      <location unit="M"> <x> 2.00 </x> <y> 0.0 </y> <z> -0.10 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 5000 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 500 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="LEFT_TIP">
      <location unit="M"> <x> 0.90 </x> <y> -1.5 </y> <z> 0.0 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 5000 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 500 </damping_coeff>
    </contact>
    <contact type="STRUCTURE" name="RIGHT_TIP">
      <location unit="M"> <x> 0.90 </x> <y> 1.5 </y> <z> 0.0 </z> </location>
      <static_friction> 0.8 </static_friction>
      <dynamic_friction> 0.5 </dynamic_friction>
      <spring_coeff unit="N/M"> 5000 </spring_coeff>
      <damping_coeff unit="N/M/SEC"> 500 </damping_coeff>
    </contact>
  </ground_reactions>

  <propulsion>
    <engine file="cmpio_motor_6kw">
      <feed>0</feed>
      <thruster file="cmpio_prop_22in">
        <sense> 1 </sense>
        <location unit="M"> <x> 0.0 </x> <y> 0.0 </y> <z> 0.0 </z> </location>
        <orient unit="DEG"> <roll> 0.0 </roll> <pitch> 0.0 </pitch> <yaw> 0.0 </yaw> </orient>
      </thruster>
    </engine>
    <!-- An electric engine needs no fuel; JSBSim still expects a tank to feed. -->
    <tank type="FUEL" number="0">
      <location unit="M"> <x> 0.90 </x> <y> 0.0 </y> <z> 0.0 </z> </location>
      <capacity unit="KG"> 0.001 </capacity>
      <contents unit="KG"> 0.001 </contents>
    </tank>
  </propulsion>

  <system file="cmpio_uav_fcs"/>

  <aerodynamics>
    <axis name="LIFT">
      <function name="aero/force/lift_alpha">
        <description>Lift from angle of attack (CL0 + CLalpha alpha to stall)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <table>
            <independentVar lookup="row">aero/alpha-rad</independentVar>
            <tableData>
              -1.5708   0.000
              -0.5236  -0.700
              -0.3491  -0.700
              -0.2618  -0.850
              -0.2094  -0.839
              -0.1745  -0.658
              -0.1396  -0.476
              -0.1047  -0.295
              -0.0698  -0.113
              -0.0349   0.068
               0.0000   0.250
               0.0349   0.432
               0.0698   0.613
               0.1047   0.795
               0.1396   0.976
               0.1745   1.158
               0.2094   1.339
               0.2269   1.360
               0.2443   1.380
               0.2618   1.320
               0.2793   1.200
               0.3142   1.050
               0.3491   0.950
               0.4363   0.900
               0.5236   0.900
               1.5708   0.000
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/force/lift_q">
        <description>Lift from pitch rate, CLq = 6</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/ci2vel</property>
          <property>velocities/q-aero-rad_sec</property>
          <value> 6.0 </value>
        </product>
      </function>
      <function name="aero/force/lift_elevator">
        <description>Lift from elevator, CLde = 0.35</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/elevator-pos-rad</property>
          <value> 0.35 </value>
        </product>
      </function>
    </axis>

    <axis name="DRAG">
      <function name="aero/force/drag_alpha">
        <description>Drag polar CD0 + CL^2/(pi e A), tabulated over alpha, separated flow beyond stall</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <table>
            <independentVar lookup="row">aero/alpha-rad</independentVar>
            <tableData>
              -1.5708   1.2088
              -0.5236   0.4253
              -0.3491   0.2215
              -0.2618   0.1266
              -0.2094   0.0630
              -0.1745   0.0522
              -0.1396   0.0440
              -0.1047   0.0385
              -0.0698   0.0355
              -0.0349   0.0352
               0.0000   0.0375
               0.0349   0.0424
               0.0698   0.0500
               0.1047   0.0601
               0.1396   0.0729
               0.1745   0.0883
               0.2094   0.1063
               0.2269   0.1295
               0.2443   0.1527
               0.2618   0.1671
               0.2793   0.1760
               0.3142   0.2043
               0.3491   0.2379
               0.4363   0.3372
               0.5236   0.4380
               1.5708   1.2088
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/force/drag_beta">
        <description>Drag from sideslip, CDbeta2 = 0.3 beta^2</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/beta-rad</property>
          <property>aero/beta-rad</property>
          <value> 0.3 </value>
        </product>
      </function>
      <function name="aero/force/drag_elevator">
        <description>Drag from elevator deflection, 0.1 de^2</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/elevator-pos-rad</property>
          <property>fcs/elevator-pos-rad</property>
          <value> 0.1 </value>
        </product>
      </function>
    </axis>

    <axis name="SIDE">
      <function name="aero/force/side_beta">
        <description>Side force from sideslip, CYbeta = -0.40</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/beta-rad</property>
          <value> -0.40 </value>
        </product>
      </function>
      <function name="aero/force/side_rudder">
        <description>Side force from rudder, CYdr = 0.15</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/rudder-pos-rad</property>
          <value> 0.15 </value>
        </product>
      </function>
    </axis>

    <axis name="ROLL">
      <function name="aero/moment/roll_beta">
        <description>Dihedral effect, Clbeta = -0.08</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/beta-rad</property>
          <value> -0.08 </value>
        </product>
      </function>
      <function name="aero/moment/roll_p">
        <description>Roll damping, Clp = -0.50</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/p-aero-rad_sec</property>
          <value> -0.50 </value>
        </product>
      </function>
      <function name="aero/moment/roll_r">
        <description>Roll due to yaw rate, Clr = 0.15</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/r-aero-rad_sec</property>
          <value> 0.15 </value>
        </product>
      </function>
      <function name="aero/moment/roll_aileron">
        <description>Aileron power, Clda = 0.15</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/left-aileron-pos-rad</property>
          <value> 0.15 </value>
        </product>
      </function>
      <function name="aero/moment/roll_rudder">
        <description>Roll from rudder, Cldr = 0.005</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/rudder-pos-rad</property>
          <value> 0.005 </value>
        </product>
      </function>
    </axis>

    <axis name="PITCH">
      <function name="aero/moment/pitch_zero">
        <description>Zero-lift pitching moment, Cm0 = 0.04</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <value> 0.04 </value>
        </product>
      </function>
      <function name="aero/moment/pitch_alpha">
        <description>Static stability, Cmalpha = -0.78 (limited beyond stall)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <table>
            <independentVar lookup="row">aero/alpha-rad</independentVar>
            <tableData>
              -1.5708   0.600
              -0.3491   0.272
               0.0000   0.000
               0.3491  -0.272
               1.5708  -0.600
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/moment/pitch_q">
        <description>Pitch damping, Cmq = -12</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>aero/ci2vel</property>
          <property>velocities/q-aero-rad_sec</property>
          <value> -12.0 </value>
        </product>
      </function>
      <function name="aero/moment/pitch_alphadot">
        <description>Downwash lag, Cmalphadot = -4</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>aero/ci2vel</property>
          <property>aero/alphadot-rad_sec</property>
          <value> -4.0 </value>
        </product>
      </function>
      <function name="aero/moment/pitch_elevator">
        <description>Elevator power, Cmde = -1.2</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>fcs/elevator-pos-rad</property>
          <value> -1.2 </value>
        </product>
      </function>
    </axis>

    <axis name="YAW">
      <function name="aero/moment/yaw_beta">
        <description>Weathercock stability, Cnbeta = 0.08</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/beta-rad</property>
          <value> 0.08 </value>
        </product>
      </function>
      <function name="aero/moment/yaw_p">
        <description>Yaw due to roll rate, Cnp = -0.04</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/p-aero-rad_sec</property>
          <value> -0.04 </value>
        </product>
      </function>
      <function name="aero/moment/yaw_r">
        <description>Yaw damping, Cnr = -0.12</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/r-aero-rad_sec</property>
          <value> -0.12 </value>
        </product>
      </function>
      <function name="aero/moment/yaw_aileron">
        <description>Adverse yaw, Cnda = -0.01</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/left-aileron-pos-rad</property>
          <value> -0.01 </value>
        </product>
      </function>
      <function name="aero/moment/yaw_rudder">
        <description>Rudder power, Cndr = -0.06</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/rudder-pos-rad</property>
          <value> -0.06 </value>
        </product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
