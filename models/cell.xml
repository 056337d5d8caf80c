<!--
  The manufacturing cell of section 5, without the arms: floor, machines that cast shade, the
  fiducial marker and the light rig. etsearch.cell attaches the two IRB 4600 arms (camera arm at
  the origin, tool arm at X = 2 a1 + L_VT facing it, eq. 60), moves the marker to L_M (eq. 74)
  and scales the lights as the scenario asks; this file alone compiles and steps as a scene.

  Frame: the visual-system frame of the paper, origin at the camera arm's base, X towards the
  tool arm, Z up. Units: metres.
-->
<mujoco model="cell">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast"/>

  <visual>
    <global offwidth="2208" offheight="1242"/>
    <headlight ambient="0.05 0.05 0.05" diffuse="0.1 0.1 0.1" specular="0 0 0"/>
    <quality shadowsize="4096"/>
    <map znear="0.01" zfar="50"/>
  </visual>

  <asset>
    <texture name="floor_tex" type="2d" builtin="checker" rgb1="0.55 0.55 0.55"
             rgb2="0.45 0.45 0.45" width="512" height="512"/>
    <material name="floor_mat" texture="floor_tex" texrepeat="12 12" reflectance="0.05"/>
    <material name="machine" rgba="0.25 0.35 0.45 1"/>
    <material name="belt" rgba="0.12 0.12 0.12 1"/>
  </asset>

  <worldbody>
    <geom name="floor" type="plane" size="8 8 0.1" pos="2.2 0 0" material="floor_mat"/>

    <!-- The fiducial marker: a 12 mm disk (eq. 66) on the floor, with a white ring around it. -->
    <body name="marker" pos="2.83 0 0">
      <geom name="marker_ring" type="cylinder" size="0.02 0.0004" pos="0 0 0.0004"
            rgba="1 1 1 1" contype="0" conaffinity="0"/>
      <geom name="marker_dot" type="cylinder" size="0.006 0.0006" pos="0 0 0.0008"
            rgba="1 0 0 1" contype="0" conaffinity="0"/>
      <site name="marker" pos="0 0 0" size="0.003"/>
    </body>

    <!-- Machines that cast shade on parts of the camera's space. -->
    <body name="cabinet_a" pos="1.4 -1.35 1.0">
      <geom type="box" size="0.5 0.35 1.0" material="machine"/>
    </body>
    <body name="cabinet_b" pos="3.3 1.45 0.9">
      <geom type="box" size="0.45 0.3 0.9" material="machine"/>
    </body>
    <body name="conveyor" pos="2.8 1.0 0.4">
      <geom type="box" size="1.6 0.25 0.04" pos="0 0 0.36" material="belt"/>
      <geom type="box" size="0.04 0.04 0.36" pos="-1.5 0 0" material="machine"/>
      <geom type="box" size="0.04 0.04 0.36" pos="1.5 0 0" material="machine"/>
    </body>
    <body name="overhead_duct" pos="1.6 0.3 3.0">
      <geom type="box" size="1.2 0.2 0.15" material="machine"/>
    </body>

    <!-- The light rig: a directional "window" light and three spot lights, all casting shadows.
         etsearch.cell scales their intensities by the scenario's light settings. -->
    <light name="window" directional="true" pos="-3 -4 6" dir="0.45 0.55 -0.7"
           diffuse="0.35 0.35 0.33" specular="0.1 0.1 0.1" castshadow="true"/>
    <light name="spot_marker" pos="2.6 -0.4 4.0" dir="0.05 0.1 -1" cutoff="35" exponent="8"
           diffuse="0.8 0.8 0.78" specular="0.2 0.2 0.2" castshadow="true"/>
    <light name="spot_left" pos="1.0 1.6 3.6" dir="0.3 -0.5 -1" cutoff="30" exponent="10"
           diffuse="0.5 0.5 0.55" specular="0.1 0.1 0.1" castshadow="true"/>
    <light name="spot_right" pos="1.6 -1.8 3.4" dir="0.2 0.5 -1" cutoff="28" exponent="12"
           diffuse="0.3 0.28 0.25" specular="0.05 0.05 0.05" castshadow="true"/>

    <camera name="overview" pos="2.2 -5.5 3.2" xyaxes="1 0 0 0 0.5 0.87" fovy="50"/>
  </worldbody>
</mujoco>
