<!--
  PJ_tool: the screwdriver held by the tool arm, a payload for the IRB 4600 flange.

  The body frame is the flange frame: +x is the approach axis (joint 6). Length PJ_tool = 127 mm
  (Table A1); the site "tool_tip" is the far end J. Mass about 0.2 kg (handle and shaft).
-->
<mujoco model="pj_tool">
  <worldbody>
    <body name="pj_tool">
      <geom name="pj_tool_handle" type="cylinder" size="0.016 0.045" pos="0.045 0 0"
            quat="0.7071067811865476 0 0.7071067811865476 0" mass="0.18"
            contype="2" conaffinity="0" rgba="0.85 0.1 0.1 1"/>
      <geom name="pj_tool_shaft" type="cylinder" size="0.003 0.0185" pos="0.1085 0 0"
            quat="0.7071067811865476 0 0.7071067811865476 0" mass="0.02"
            contype="2" conaffinity="0" rgba="0.7 0.7 0.72 1"/>
      <site name="tool_tip" pos="0.127 0 0" size="0.003"/>
    </body>
  </worldbody>
</mujoco>
