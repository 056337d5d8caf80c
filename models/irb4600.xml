<!--
  ABB IRB 4600-45/2.05, the arm of the paper (Appendix A), for MuJoCo and Pinocchio.

  Kinematics (Table A1 of the paper, ABB's published axis points, in mm):
    joint 1 at (0, 0, 0)        axis z
    joint 2 at (175, 0, 495)    axis y      a1 = 175, L1 = 495
    joint 3 at (175, 0, 1395)   axis y      L2 = 900
    joint 4 on z = 1570         axis x      L3 = 175 (elbow offset)
    joint 5 at (1135, 0, 1570)  axis y      L4 = 960 (forearm), wrist centre H
    joint 6 at (1270, 0, 1570)  axis x      Lt = 135, flange point P
  In the zero configuration every body frame is parallel to the base frame, the upper arm is
  vertical and the forearm points along +x. Positive q2 tilts the upper arm forward (+x),
  positive q3 tilts the forearm down, as on the real robot.

  Joint limits: Table A2 (degrees below, radians in the file).
    axis 1 +-180, axis 2 -90..+150, axis 3 -180..+75, axis 4 +-400, axis 5 -125..+120, axis 6 +-400
  Joint speed limits (ABB data sheet): 175, 175, 175, 250, 250, 360 deg/s, stored below as the
  custom numeric "max_joint_speed" in rad/s.

  Inertia. ABB publishes no CAD or inertial data. The moving links carry a published third-party
  estimate of the link masses, 45, 65, 40, 28, 17 and 5 kg (about 425 kg with the 225 kg base),
  placed on the geometric primitives below, which also give the arm its look. MuJoCo and
  Pinocchio both compute each body's inertia from these primitives (uniform density per geom),
  so the tensors are physically valid by construction and identical in both engines. Treat the
  dynamics as a plausible arm of the right size and mass, not as ABB's identified model.

  The arm's geoms do not collide (contype = 2, conaffinity = 0, so no pair of bits matches; not
  0 and 0, which Pinocchio's MJCF parser reads as visual-only and massless): interference between
  the two arms
  of the cell is excluded by the operational space (section 5.1 of the paper), not by contacts.

  Payloads (the Zed-2-like camera, the PJ_tool screwdriver) are separate files that
  etsearch.assets inserts into the body "link6" at the site "flange".
-->
<mujoco model="irb4600">
  <compiler angle="radian" autolimits="true" inertiafromgeom="true"/>

  <default>
    <default class="irb4600">
      <joint type="hinge" limited="true"/>
      <geom contype="2" conaffinity="0" rgba="0.93 0.45 0.10 1"/>
      <default class="irb4600_dark">
        <geom rgba="0.20 0.20 0.22 1"/>
      </default>
    </default>
  </default>

  <custom>
    <!-- deg/s: 175 175 175 250 250 360 -->
    <numeric name="max_joint_speed" data="3.0543261909900767 3.0543261909900767 3.0543261909900767 4.363323129985824 4.363323129985824 6.283185307179586"/>
  </custom>

  <worldbody>
    <body name="base" childclass="irb4600">
      <!-- 225 kg foot and pedestal; fixed, so its inertia plays no role in the dynamics -->
      <geom name="base_foot" class="irb4600_dark" type="box" size="0.33 0.33 0.05" pos="0 0 0.05" mass="150"/>
      <geom name="base_pedestal" type="cylinder" size="0.25 0.075" pos="0 0 0.175" mass="75"/>

      <body name="link1" pos="0 0 0">
        <!-- turret, 45 kg -->
        <joint name="joint1" axis="0 0 1" range="-3.141592653589793 3.141592653589793"/>
        <geom name="link1_turret" type="cylinder" size="0.23 0.1" pos="0 0 0.35" mass="30"/>
        <geom name="link1_shoulder" type="box" size="0.15 0.17 0.09" pos="0.12 0 0.45" mass="15"/>

        <body name="link2" pos="0.175 0 0.495">
          <!-- upper arm, 65 kg -->
          <joint name="joint2" axis="0 1 0" range="-1.5707963267948966 2.6179938779914944"/>
          <geom name="link2_hub" class="irb4600_dark" type="cylinder" size="0.16 0.13" quat="0.7071067811865476 0.7071067811865476 0 0" mass="10"/>
          <geom name="link2_arm" type="capsule" fromto="0 0 0 0 0 0.9" size="0.11" mass="55"/>

          <body name="link3" pos="0 0 0.9">
            <!-- elbow housing with the axis-4 motor, 40 kg -->
            <joint name="joint3" axis="0 1 0" range="-3.141592653589793 1.3089969389957472"/>
            <geom name="link3_hub" class="irb4600_dark" type="cylinder" size="0.14 0.12" quat="0.7071067811865476 0.7071067811865476 0 0" mass="10"/>
            <geom name="link3_housing" type="box" size="0.17 0.14 0.16" pos="0.02 0 0.12" mass="30"/>

            <body name="link4" pos="0 0 0.175">
              <!-- forearm tube, 28 kg -->
              <joint name="joint4" axis="1 0 0" range="-6.981317007977318 6.981317007977318"/>
              <geom name="link4_forearm" type="capsule" fromto="0.2 0 0 0.84 0 0" size="0.085" mass="28"/>

              <body name="link5" pos="0.96 0 0">
                <!-- wrist, 17 kg; its origin is the wrist centre H -->
                <joint name="joint5" axis="0 1 0" range="-2.181661564992912 2.0943951023931953"/>
                <geom name="link5_wrist" type="cylinder" size="0.08 0.09" quat="0.7071067811865476 0.7071067811865476 0 0" mass="12"/>
                <geom name="link5_nose" type="box" size="0.05 0.065 0.065" pos="0.06 0 0" mass="5"/>

                <body name="link6" pos="0.135 0 0">
                  <!-- flange, 5 kg; its origin is the flange point P -->
                  <joint name="joint6" axis="1 0 0" range="-6.981317007977318 6.981317007977318"/>
                  <geom name="link6_flange" class="irb4600_dark" type="cylinder" size="0.06 0.0125" pos="-0.0125 0 0" quat="0.7071067811865476 0 0.7071067811865476 0" mass="5"/>
                  <site name="flange" pos="0 0 0" size="0.01"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
