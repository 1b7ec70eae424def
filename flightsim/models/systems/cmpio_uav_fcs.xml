<?xml version="1.0"?>
<!--
  Flight control system of cmpio_uav: three direct-drive channels (no mixing, no stability augmentation;
  the Python autopilot closes every loop). Sign conventions, as on JSBSim's c172p:
    fcs/aileron-cmd-norm  +1 = roll right  (left aileron trailing edge down)
    fcs/elevator-cmd-norm +1 = nose down   (trailing edge down)
    fcs/rudder-cmd-norm   +1 = yaw left    (trailing edge left)
  The trim commands are summed into each channel: JSBSim's trim drives fcs/pitch-trim-cmd-norm and
  cannot trim pitch without it.
-->
<system name="cmpio_uav_fcs">
  <channel name="Pitch">
    <summer name="fcs/pitch-trim-sum">
      <input>fcs/elevator-cmd-norm</input>
      <input>fcs/pitch-trim-cmd-norm</input>
      <clipto><min>-1</min><max>1</max></clipto>
    </summer>
    <aerosurface_scale name="fcs/elevator-control">
      <input>fcs/pitch-trim-sum</input>
      <range><min>-0.3491</min><max>0.3491</max></range>
      <output>fcs/elevator-pos-rad</output>
    </aerosurface_scale>
  </channel>

  <channel name="Roll">
    <summer name="fcs/roll-trim-sum">
      <input>fcs/aileron-cmd-norm</input>
      <input>fcs/roll-trim-cmd-norm</input>
      <clipto><min>-1</min><max>1</max></clipto>
    </summer>
    <aerosurface_scale name="fcs/left-aileron-control">
      <input>fcs/roll-trim-sum</input>
      <range><min>-0.3491</min><max>0.3491</max></range>
      <output>fcs/left-aileron-pos-rad</output>
    </aerosurface_scale>
    <aerosurface_scale name="fcs/right-aileron-control">
      <input>fcs/roll-trim-sum</input>
      <range><min>0.3491</min><max>-0.3491</max></range>
      <output>fcs/right-aileron-pos-rad</output>
    </aerosurface_scale>
  </channel>

  <channel name="Yaw">
    <summer name="fcs/yaw-trim-sum">
      <input>fcs/rudder-cmd-norm</input>
      <input>fcs/yaw-trim-cmd-norm</input>
      <clipto><min>-1</min><max>1</max></clipto>
    </summer>
    <aerosurface_scale name="fcs/rudder-control">
      <input>fcs/yaw-trim-sum</input>
      <range><min>-0.4363</min><max>0.4363</max></range>
      <output>fcs/rudder-pos-rad</output>
    </aerosurface_scale>
  </channel>
</system>
