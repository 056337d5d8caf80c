<!--
  Zed-2-like stereo camera body, a payload for the IRB 4600 flange (see irb4600.xml).

  The body frame is the flange frame: +x is the approach axis (joint 6), the camera looks along +x.
  Dimensions: 175 mm wide (baseline direction, +y), 30 mm high, and PJ_camera = 34 mm deep along
  the optical axis, as in section 5.1 of the paper; the optical centre C sits in the middle of the
  depth, PC = 17 mm (site "optical_center"). The two lenses are 120 mm apart (Table A3, B).
  Mass 170 g (Table A3).

  The two eyes are MuJoCo cameras at the optical-centre plane, 60 mm either side of C, looking
  along +x with image right along +y: focal length 2.8 mm on a 5.23 x 2.94 mm sensor at
  1920 x 1080 (Table A3; 2 atan(2.94 / 5.6) = 55.4 deg vertical field of view). The scene sets
  the resolution the scenario asks for (offwidth/offheight allow 2208 x 1242).
-->
<mujoco model="zed2">
  <worldbody>
    <body name="zed2">
      <geom name="zed2_shell" type="box" size="0.017 0.0875 0.015" pos="0.017 0 0" mass="0.17"
            contype="2" conaffinity="0" rgba="0.12 0.12 0.14 1"/>
      <geom name="zed2_lens_left" type="cylinder" size="0.011 0.001" pos="0.0345 -0.06 0"
            quat="0.7071067811865476 0 0.7071067811865476 0" mass="0.0001" contype="2" conaffinity="0" rgba="0.3 0.3 0.5 1"/>
      <geom name="zed2_lens_right" type="cylinder" size="0.011 0.001" pos="0.0345 0.06 0"
            quat="0.7071067811865476 0 0.7071067811865476 0" mass="0.0001" contype="2" conaffinity="0" rgba="0.3 0.3 0.5 1"/>
      <site name="optical_center" pos="0.017 0 0" size="0.005"/>
      <camera name="zed2_left" pos="0.017 -0.06 0" xyaxes="0 1 0 0 0 -1"
              sensorsize="0.00523 0.00294" focal="0.0028 0.0028" resolution="1920 1080"/>
      <camera name="zed2_right" pos="0.017 0.06 0" xyaxes="0 1 0 0 0 -1"
              sensorsize="0.00523 0.00294" focal="0.0028 0.0028" resolution="1920 1080"/>
      <site name="camera_far_end" pos="0.034 0 0" size="0.003"/>
    </body>
  </worldbody>
</mujoco>
