<?xml version="1.0"?>
<!--
  cmpio_prop_22in: fixed-pitch two-blade propeller, 0.56 m (22 in) diameter, pitch/diameter about 1.0,
  sized for 40-60 m/s at 4-5 km MSL with the 6 kW motor (advance ratio 0.7-0.95 in cruise).

  The C_T(J) and C_P(J) tables are generic, not a measured propeller: C_T falls from 0.11 at J = 0 to
  zero near J = 1.25 and the efficiency eta = J C_T / C_P peaks at about 0.80 near J = 0.8, the shape of
  the fixed-pitch charts in McCormick, "Aerodynamics, Aeronautics and Flight Mechanics" (2nd ed., 1995,
  ch. 6) for a blade angle of about 20-25 deg at 0.75 R. C_P rises to a maximum at mid J as real
  high-pitch propellers do; beyond J = 1.25 the propeller windmills (negative C_T and C_P).
  Inertia: two 0.09 kg blades as rods about the hub, (1/3) m R^2 each, about 0.0047 kg m2, plus hub,
  spinner and the outrunner motor's rotor: 0.02 kg m2 in all. (Below about 0.01 JSBSim's trim, which
  iterates the propeller to a steady speed, diverged.)
-->
<propeller name="cmpio_prop_22in">
  <ixx unit="KG*M2"> 0.02 </ixx>
  <diameter unit="IN"> 22 </diameter>
  <numblades> 2 </numblades>
  <gearratio> 1.0 </gearratio>

  <table name="C_THRUST" type="internal">
    <tableData>
      0.00   0.110
      0.20   0.106
      0.40   0.099
      0.60   0.088
      0.80   0.070
      1.00   0.044
      1.10   0.028
      1.20   0.010
      1.30  -0.008
      1.50  -0.040
      2.00  -0.100
      3.00  -0.150
    </tableData>
  </table>

  <table name="C_POWER" type="internal">
    <tableData>
      0.00   0.058
      0.20   0.061
      0.40   0.066
      0.60   0.071
      0.80   0.070
      1.00   0.058
      1.10   0.050
      1.20   0.040
      1.30   0.026
      1.50  -0.005
      2.00  -0.050
      3.00  -0.090
    </tableData>
  </table>
</propeller>
