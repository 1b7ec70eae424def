<?xml version="1.0"?>
<!--
  cmpio_motor_6kw: brushless DC motor for the cmpio_uav airframe, 6 kW continuous shaft power.
  JSBSim's electric engine gives power = throttle * rated power at any altitude (no lapse), which is
  the property that lets the UAV keep its climb margin on a 4-5 km MSL plateau.
  6 kW is about 240 W/kg for a 25 kg airframe, the upper end of the 150-250 W/kg that small
  electric fixed-wing UAVs carry (Gundlach, "Designing Unmanned Aircraft Systems", AIAA 2012, ch. 8).
-->
<electric_engine name="cmpio_motor_6kw">
  <power unit="WATTS"> 6000.0 </power>
</electric_engine>
