<!--
  PR2 (Willow Garage), simplified for the tabletop pick-and-place task.

  Kinematics follow the PR2: a holonomic base, a lifting torso, a pan/tilt head carrying
  the RGB-D camera, and two 7-DOF arms (shoulder pan/lift, upper-arm roll, elbow flex,
  forearm roll, wrist flex/roll) with 0.4 m upper arms and 0.321 m forearms, ending in
  parallel two-finger grippers. Geometry is primitive shapes with PR2-like proportions.
  The PR2's arms are spring counterbalanced; gravity compensation (gravcomp) stands in
  for that on every robot body.

  Only the grippers collide (with the world, not with the robot): arm links are visual,
  so a planned motion is never stopped by its own shoulder.

  Joint zero: arms stretched forward along +x, head level, torso fully down.
  The simulator's home pose (pr2_sim/robot.py) lifts the torso by 0.2 m and tilts the
  head down by 0.75 rad, which puts the camera at (0.015, 0.022, 1.39) looking along +x.
-->
<mujoco model="pr2">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="5"/>

  <default>
    <default class="pr2">
      <joint damping="2" armature="0.05"/>
      <geom contype="0" conaffinity="0" group="2" density="400"/>
      <position forcerange="-200 200"/>
      <default class="base_joint">
        <joint damping="500" armature="10"/>
        <position kp="50000" kv="5000" forcerange="-20000 20000"/>
      </default>
      <default class="torso">
        <joint damping="500" armature="5"/>
        <position kp="50000" kv="5000" forcerange="-20000 20000" ctrlrange="0 0.33"/>
      </default>
      <default class="head">
        <joint damping="2" armature="0.1"/>
        <position kp="200" kv="20"/>
      </default>
      <default class="shoulder">
        <joint damping="5" armature="0.2"/>
        <position kp="800" kv="60"/>
      </default>
      <default class="elbow">
        <joint damping="3" armature="0.1"/>
        <position kp="500" kv="35"/>
      </default>
      <default class="wrist">
        <joint damping="1" armature="0.05"/>
        <position kp="150" kv="8" forcerange="-50 50"/>
      </default>
      <default class="finger">
        <joint type="slide" range="0 0.045" damping="5" armature="0.05"/>
        <position kp="300" kv="20" ctrlrange="0 0.045" forcerange="-60 60"/>
        <geom type="box" contype="2" conaffinity="1" group="3" density="1500"
              friction="1.5 0.02 0.002" solref="0.005 1" material="pr2_black"/>
      </default>
    </default>
  </default>

  <asset>
    <material name="pr2_grey" rgba="0.42 0.42 0.44 1" specular="0.3"/>
    <material name="pr2_white" rgba="0.86 0.86 0.86 1" specular="0.3"/>
    <material name="pr2_black" rgba="0.08 0.08 0.08 1" specular="0.2"/>
    <material name="pr2_blue" rgba="0.22 0.38 0.62 1" specular="0.3"/>
  </asset>

  <worldbody>
    <body name="base_footprint" childclass="pr2" gravcomp="1">
      <joint name="base_x_joint" class="base_joint" type="slide" axis="1 0 0"/>
      <joint name="base_y_joint" class="base_joint" type="slide" axis="0 1 0"/>
      <!-- the course's world joint: the whole robot turns about the vertical through the base
           centre (its world_joint_controller; the simulator rate-limits the turn, pr2_sim/robot.py) -->
      <joint name="world_joint" class="base_joint" type="hinge" axis="0 0 1" range="-3.1416 3.1416"/>
      <body name="base_link" pos="0 0 0.051" gravcomp="1">
        <!-- 0.65 m square base with bumpers, four casters -->
        <geom name="base_body" type="box" size="0.325 0.325 0.13" pos="0 0 0.13" material="pr2_grey"/>
        <geom name="base_bumper" type="box" size="0.33 0.33 0.02" pos="0 0 0.02" material="pr2_black"/>
        <geom name="base_top" type="box" size="0.3 0.3 0.01" pos="0 0 0.27" material="pr2_white"/>
        <geom type="cylinder" size="0.05 0.02" pos="0.22 0.22 -0.001" euler="1.5708 0 0" material="pr2_black"/>
        <geom type="cylinder" size="0.05 0.02" pos="0.22 -0.22 -0.001" euler="1.5708 0 0" material="pr2_black"/>
        <geom type="cylinder" size="0.05 0.02" pos="-0.22 0.22 -0.001" euler="1.5708 0 0" material="pr2_black"/>
        <geom type="cylinder" size="0.05 0.02" pos="-0.22 -0.22 -0.001" euler="1.5708 0 0" material="pr2_black"/>
        <!-- fixed spine the torso slides along -->
        <geom name="spine" type="box" size="0.09 0.16 0.26" pos="-0.12 0 0.54" material="pr2_grey"/>

        <body name="torso_lift_link" pos="-0.05 0 0.739" gravcomp="1">
          <joint name="torso_lift_joint" class="torso" type="slide" axis="0 0 1" range="0 0.33"/>
          <geom name="torso_chest" type="box" size="0.13 0.21 0.11" pos="-0.06 0 -0.03" material="pr2_white"/>
          <geom name="torso_column" type="box" size="0.08 0.14 0.2" pos="-0.07 0 -0.3" material="pr2_grey"/>

          <body name="head_pan_link" pos="-0.01707 0 0.38" gravcomp="1">
            <joint name="head_pan_joint" class="head" axis="0 0 1" range="-3.007 3.007"/>
            <geom type="cylinder" size="0.05 0.04" pos="0 0 -0.06" material="pr2_black"/>
            <body name="head_tilt_link" pos="0.08207 0 0.02" gravcomp="1">
              <joint name="head_tilt_joint" class="head" axis="0 1 0" range="-0.471 1.396"/>
              <!-- head plate and sensor bar sit behind the camera's optical centre -->
              <geom name="head_plate" type="box" size="0.06 0.14 0.05" pos="-0.09 0 0.02" material="pr2_grey"/>
              <geom name="sensor_bar" type="box" size="0.02 0.13 0.02" pos="-0.03 0 0.0" material="pr2_black"/>
              <!-- RGB-D camera: looks along the link's +x, image up = link +z.
                   fovy 55.311 deg = horizontal FOV 1.5 rad at 1024 x 576 -->
              <camera name="head_rgbd" pos="0 0.022 0" xyaxes="0 -1 0 0 0 1" fovy="55.31114554"/>
            </body>
          </body>

          <!-- ======================= right arm ======================= -->
          <body name="r_shoulder_pan_link" pos="0 -0.188 0" gravcomp="1">
            <joint name="r_shoulder_pan_joint" class="shoulder" axis="0 0 1" range="-2.2854 0.7146"/>
            <geom type="cylinder" size="0.1 0.11" pos="0 0 -0.06" material="pr2_white"/>
            <body name="r_shoulder_lift_link" pos="0.1 0 0" gravcomp="1">
              <joint name="r_shoulder_lift_joint" class="shoulder" axis="0 1 0" range="-0.5236 1.3963"/>
              <geom type="sphere" size="0.085" material="pr2_grey"/>
              <body name="r_upper_arm_roll_link" gravcomp="1">
                <joint name="r_upper_arm_roll_joint" class="shoulder" axis="1 0 0" range="-3.9 0.8"/>
                <geom type="capsule" fromto="0.08 0 0 0.34 0 0" size="0.06" material="pr2_blue"/>
                <body name="r_elbow_flex_link" pos="0.4 0 0" gravcomp="1">
                  <joint name="r_elbow_flex_joint" class="elbow" axis="0 1 0" range="-2.3213 0"/>
                  <geom type="sphere" size="0.06" material="pr2_grey"/>
                  <body name="r_forearm_roll_link" gravcomp="1">
                    <joint name="r_forearm_roll_joint" class="elbow" axis="1 0 0"/>
                    <geom type="capsule" fromto="0.07 0 0 0.27 0 0" size="0.048" material="pr2_white"/>
                    <body name="r_wrist_flex_link" pos="0.321 0 0" gravcomp="1">
                      <joint name="r_wrist_flex_joint" class="wrist" axis="0 1 0" range="-2.18 0"/>
                      <geom type="sphere" size="0.04" material="pr2_grey"/>
                      <body name="r_gripper_palm_link" gravcomp="1">
                        <joint name="r_wrist_roll_joint" class="wrist" axis="1 0 0"/>
                        <geom type="cylinder" size="0.035 0.02" pos="0.04 0 0" euler="0 1.5708 0" material="pr2_black"/>
                        <geom type="box" size="0.04 0.045 0.025" pos="0.095 0 0" material="pr2_grey"/>
                        <site name="r_gripper_tool_frame" pos="0.18 0 0" size="0.005"/>
                        <body name="r_gripper_l_finger_link" pos="0.135 0 0" gravcomp="1">
                          <joint name="r_gripper_l_finger_joint" class="finger" axis="0 1 0"/>
                          <geom name="r_gripper_l_finger_pad" class="finger" size="0.032 0.005 0.012" pos="0.032 0.005 0"/>
                        </body>
                        <body name="r_gripper_r_finger_link" pos="0.135 0 0" gravcomp="1">
                          <joint name="r_gripper_r_finger_joint" class="finger" axis="0 -1 0"/>
                          <geom name="r_gripper_r_finger_pad" class="finger" size="0.032 0.005 0.012" pos="0.032 -0.005 0"/>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>

          <!-- ======================= left arm (mirror image) ======================= -->
          <body name="l_shoulder_pan_link" pos="0 0.188 0" gravcomp="1">
            <joint name="l_shoulder_pan_joint" class="shoulder" axis="0 0 1" range="-0.7146 2.2854"/>
            <geom type="cylinder" size="0.1 0.11" pos="0 0 -0.06" material="pr2_white"/>
            <body name="l_shoulder_lift_link" pos="0.1 0 0" gravcomp="1">
              <joint name="l_shoulder_lift_joint" class="shoulder" axis="0 1 0" range="-0.5236 1.3963"/>
              <geom type="sphere" size="0.085" material="pr2_grey"/>
              <body name="l_upper_arm_roll_link" gravcomp="1">
                <joint name="l_upper_arm_roll_joint" class="shoulder" axis="1 0 0" range="-0.8 3.9"/>
                <geom type="capsule" fromto="0.08 0 0 0.34 0 0" size="0.06" material="pr2_blue"/>
                <body name="l_elbow_flex_link" pos="0.4 0 0" gravcomp="1">
                  <joint name="l_elbow_flex_joint" class="elbow" axis="0 1 0" range="-2.3213 0"/>
                  <geom type="sphere" size="0.06" material="pr2_grey"/>
                  <body name="l_forearm_roll_link" gravcomp="1">
                    <joint name="l_forearm_roll_joint" class="elbow" axis="1 0 0"/>
                    <geom type="capsule" fromto="0.07 0 0 0.27 0 0" size="0.048" material="pr2_white"/>
                    <body name="l_wrist_flex_link" pos="0.321 0 0" gravcomp="1">
                      <joint name="l_wrist_flex_joint" class="wrist" axis="0 1 0" range="-2.18 0"/>
                      <geom type="sphere" size="0.04" material="pr2_grey"/>
                      <body name="l_gripper_palm_link" gravcomp="1">
                        <joint name="l_wrist_roll_joint" class="wrist" axis="1 0 0"/>
                        <geom type="cylinder" size="0.035 0.02" pos="0.04 0 0" euler="0 1.5708 0" material="pr2_black"/>
                        <geom type="box" size="0.04 0.045 0.025" pos="0.095 0 0" material="pr2_grey"/>
                        <site name="l_gripper_tool_frame" pos="0.18 0 0" size="0.005"/>
                        <body name="l_gripper_l_finger_link" pos="0.135 0 0" gravcomp="1">
                          <joint name="l_gripper_l_finger_joint" class="finger" axis="0 1 0"/>
                          <geom name="l_gripper_l_finger_pad" class="finger" size="0.032 0.005 0.012" pos="0.032 0.005 0"/>
                        </body>
                        <body name="l_gripper_r_finger_link" pos="0.135 0 0" gravcomp="1">
                          <joint name="l_gripper_r_finger_joint" class="finger" axis="0 -1 0"/>
                          <geom name="l_gripper_r_finger_pad" class="finger" size="0.032 0.005 0.012" pos="0.032 -0.005 0"/>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <equality>
    <!-- each gripper's fingers move together (one motor, a parallel linkage on the PR2) -->
    <joint name="r_gripper_coupling" joint1="r_gripper_r_finger_joint" joint2="r_gripper_l_finger_joint"/>
    <joint name="l_gripper_coupling" joint1="l_gripper_r_finger_joint" joint2="l_gripper_l_finger_joint"/>
  </equality>

  <actuator>
    <position name="base_x" class="base_joint" joint="base_x_joint"/>
    <position name="base_y" class="base_joint" joint="base_y_joint"/>
    <position name="world_joint_controller" class="base_joint" joint="world_joint" ctrlrange="-3.1416 3.1416"/>
    <position name="torso_lift" class="torso" joint="torso_lift_joint"/>
    <position name="head_pan" class="head" joint="head_pan_joint" ctrlrange="-3.007 3.007"/>
    <position name="head_tilt" class="head" joint="head_tilt_joint" ctrlrange="-0.471 1.396"/>

    <position name="r_shoulder_pan" class="shoulder" joint="r_shoulder_pan_joint" ctrlrange="-2.2854 0.7146"/>
    <position name="r_shoulder_lift" class="shoulder" joint="r_shoulder_lift_joint" ctrlrange="-0.5236 1.3963"/>
    <position name="r_upper_arm_roll" class="shoulder" joint="r_upper_arm_roll_joint" ctrlrange="-3.9 0.8"/>
    <position name="r_elbow_flex" class="elbow" joint="r_elbow_flex_joint" ctrlrange="-2.3213 0"/>
    <position name="r_forearm_roll" class="elbow" joint="r_forearm_roll_joint"/>
    <position name="r_wrist_flex" class="wrist" joint="r_wrist_flex_joint" ctrlrange="-2.18 0"/>
    <position name="r_wrist_roll" class="wrist" joint="r_wrist_roll_joint"/>
    <position name="r_gripper" class="finger" joint="r_gripper_l_finger_joint"/>

    <position name="l_shoulder_pan" class="shoulder" joint="l_shoulder_pan_joint" ctrlrange="-0.7146 2.2854"/>
    <position name="l_shoulder_lift" class="shoulder" joint="l_shoulder_lift_joint" ctrlrange="-0.5236 1.3963"/>
    <position name="l_upper_arm_roll" class="shoulder" joint="l_upper_arm_roll_joint" ctrlrange="-0.8 3.9"/>
    <position name="l_elbow_flex" class="elbow" joint="l_elbow_flex_joint" ctrlrange="-2.3213 0"/>
    <position name="l_forearm_roll" class="elbow" joint="l_forearm_roll_joint"/>
    <position name="l_wrist_flex" class="wrist" joint="l_wrist_flex_joint" ctrlrange="-2.18 0"/>
    <position name="l_wrist_roll" class="wrist" joint="l_wrist_roll_joint"/>
    <position name="l_gripper" class="finger" joint="l_gripper_l_finger_joint"/>
  </actuator>
</mujoco>
