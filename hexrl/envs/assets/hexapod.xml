<!--
The 18-DoF hexapod of the lab's code (ppo_cpp's hexapod_v2.urdf, robot "pexod"), rebuilt for
MuJoCo. The paper's text says only that its model "is designed to resemble a physical robot".

Geometry, masses and inertias are the URDF's collision boxes, foot spheres and inertials
(shared/reference/hexapod-facts.md §1). +x is forward, +y left; legs are numbered 0..5 from
front-right clockwise (seen from above) to front-left, and each leg has, in this order, a hip yaw
joint (body_leg_k), a hip pitch joint (leg_k_1_2) and a knee (leg_k_2_3, axis 0 -1 0 as in the URDF).
The joint order of qpos, qvel, ctrl and the observations is leg-major: 6 + 3k + j in DART's terms.

Choices made where DART and MuJoCo differ, each checked by tests/envs/test_model.py:
- Control period 15 ms = 3 physics steps of 5 ms. Against a 1 ms reference, 200 random periodic
  gaits walk distances with Pearson 0.94 / Spearman 0.95 (median |dx| 6 cm); 3 ms gives 0.95 and
  2.5 ms 0.97 at 0.6x and 0.55x the speed. Legged contact is chaotic (a 1e-6 rad change of the
  initial pose alone costs about 0.99), so the coarser step changes fitnesses a little and
  rankings hardly, and it buys 1.6x the frames per second.
- Joint armature 0.002 kg m2. DART has none, but with none the 20 g coxae and 90 g tibiae made
  MuJoCo report "Nan, Inf or huge value in QACC" for 60-100% of random-target episodes at 5 ms.
  0.002 is of the order of a geared hobby servo's reflected rotor inertia, and it also halves the
  distance error from the timestep (Pearson 0.92 with 0.001).
- Actuators are position servos, so ctrl is the joint target in radians and an open-loop control
  sequence runs with no Python in the loop. DART's servo closes 1/pi of the error per 15 ms step,
  a first-order lag of pi * 15 ms = 47 ms. Here kv / kp = 1 / 21.22 s gives the same lag: a
  0.1 rad step of every target is followed to 63% in 45-50 ms, with the legs in free fall.
  kv = 1 N m s/rad is large enough that the joints are overdamped (kv^2 > 4 I kp) and the stance
  sags by under a millimetre; implicitfast integrates the damping implicitly, so it stays stable.
  The force limit is the URDF's effort, 4 N m. DART's 5 rad/s velocity cap has no counterpart:
  large target steps are limited by the 4 N m force limit instead.
- Contacts: friction 1 (sliding), pyramidal cone as DART's boxed friction, condim 3, default
  solref. Every robot geom collides with every non-adjacent body (MuJoCo filters parent-child
  pairs, as DART does), so leg-leg and femur-body collisions happen as in the lab's DART setup.
- warmstart is disabled: mujoco.rollout zeroes the solver warmstart at each call, so with it on,
  stepping one control step per call and running a whole episode in one call would differ in the
  last bits. Disabled, they are bitwise equal, at no measurable cost.
- The contact sensors count contacts that involve either geom of a lower leg (tibia box or foot
  sphere) with anything; they give the per-leg contact flags of the descriptor.
-->
<mujoco model="hexapod">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast" cone="pyramidal">
    <flag warmstart="disable"/>
  </option>

  <default>
    <joint type="hinge" range="-1.5708 1.5708" armature="0.002" damping="0"/>
    <geom condim="3" friction="1 0.005 0.0001"/>
    <position kp="21.22" kv="1.0" forcerange="-4 4" ctrlrange="-1.5708 1.5708"/>
    <default class="coxa">
      <geom type="box" pos="0.028 0 0" size="0.0305 0.0205 0.0205"/>
    </default>
    <default class="femur">
      <geom type="box" pos="0.0405 0 0" size="0.04175 0.0212 0.01425"/>
    </default>
    <default class="tibia">
      <geom type="box" pos="0.039 0 -0.03195" size="0.013 0.013 0.079"/>
    </default>
    <default class="foot">
      <geom type="sphere" pos="0.039 0 -0.11095" size="0.025"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="10 10 0.1"/>
    <body name="base_link" pos="0 0 0.15">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="0.6791" diaginertia="0.001854 0.003218 0.004888"/>
      <geom name="base_link" type="box" size="0.114 0.0905 0.021"/>
      <!-- leg 0: front-right -->
      <body name="leg_0_1" pos="0.093 -0.053 0" euler="0 0 -0.7864">
        <joint name="body_leg_0" axis="0 0 1"/>
        <inertial pos="0.028 0 0" mass="0.0199" diaginertia="6.158e-6 5.830e-6 5.830e-6"/>
        <geom name="leg_0_1" class="coxa"/>
        <body name="leg_0_2" pos="0.056 0 0">
          <joint name="leg_0_1_2" axis="0 1 0"/>
          <inertial pos="0.0405 0 0" mass="0.1872" diaginertia="3.154e-5 1.896e-4 1.972e-4"/>
          <geom name="leg_0_2" class="femur"/>
          <body name="leg_0_3" pos="0.081 0 0">
            <joint name="leg_0_2_3" axis="0 -1 0"/>
            <inertial pos="0.039 0 -0.03195" mass="0.0911" fullinertia="1.668e-4 1.605e-4 2.741e-5 0 9.703e-6 0"/>
            <geom name="leg_0_3_tibia" class="tibia"/>
            <geom name="leg_0_3_foot" class="foot"/>
          </body>
        </body>
      </body>
      <!-- leg 1: middle-right -->
      <body name="leg_1_1" pos="0.0 -0.075 0" euler="0 0 -1.5708">
        <joint name="body_leg_1" axis="0 0 1"/>
        <inertial pos="0.028 0 0" mass="0.0199" diaginertia="6.158e-6 5.830e-6 5.830e-6"/>
        <geom name="leg_1_1" class="coxa"/>
        <body name="leg_1_2" pos="0.056 0 0">
          <joint name="leg_1_1_2" axis="0 1 0"/>
          <inertial pos="0.0405 0 0" mass="0.1872" diaginertia="3.154e-5 1.896e-4 1.972e-4"/>
          <geom name="leg_1_2" class="femur"/>
          <body name="leg_1_3" pos="0.081 0 0">
            <joint name="leg_1_2_3" axis="0 -1 0"/>
            <inertial pos="0.039 0 -0.03195" mass="0.0911" fullinertia="1.668e-4 1.605e-4 2.741e-5 0 9.703e-6 0"/>
            <geom name="leg_1_3_tibia" class="tibia"/>
            <geom name="leg_1_3_foot" class="foot"/>
          </body>
        </body>
      </body>
      <!-- leg 2: rear-right -->
      <body name="leg_2_1" pos="-0.093 -0.053 0" euler="0 0 -2.3562">
        <joint name="body_leg_2" axis="0 0 1"/>
        <inertial pos="0.028 0 0" mass="0.0199" diaginertia="6.158e-6 5.830e-6 5.830e-6"/>
        <geom name="leg_2_1" class="coxa"/>
        <body name="leg_2_2" pos="0.056 0 0">
          <joint name="leg_2_1_2" axis="0 1 0"/>
          <inertial pos="0.0405 0 0" mass="0.1872" diaginertia="3.154e-5 1.896e-4 1.972e-4"/>
          <geom name="leg_2_2" class="femur"/>
          <body name="leg_2_3" pos="0.081 0 0">
            <joint name="leg_2_2_3" axis="0 -1 0"/>
            <inertial pos="0.039 0 -0.03195" mass="0.0911" fullinertia="1.668e-4 1.605e-4 2.741e-5 0 9.703e-6 0"/>
            <geom name="leg_2_3_tibia" class="tibia"/>
            <geom name="leg_2_3_foot" class="foot"/>
          </body>
        </body>
      </body>
      <!-- leg 3: rear-left -->
      <body name="leg_3_1" pos="-0.093 0.053 0" euler="0 0 2.3516">
        <joint name="body_leg_3" axis="0 0 1"/>
        <inertial pos="0.028 0 0" mass="0.0199" diaginertia="6.158e-6 5.830e-6 5.830e-6"/>
        <geom name="leg_3_1" class="coxa"/>
        <body name="leg_3_2" pos="0.056 0 0">
          <joint name="leg_3_1_2" axis="0 1 0"/>
          <inertial pos="0.0405 0 0" mass="0.1872" diaginertia="3.154e-5 1.896e-4 1.972e-4"/>
          <geom name="leg_3_2" class="femur"/>
          <body name="leg_3_3" pos="0.081 0 0">
            <joint name="leg_3_2_3" axis="0 -1 0"/>
            <inertial pos="0.039 0 -0.03195" mass="0.0911" fullinertia="1.668e-4 1.605e-4 2.741e-5 0 9.703e-6 0"/>
            <geom name="leg_3_3_tibia" class="tibia"/>
            <geom name="leg_3_3_foot" class="foot"/>
          </body>
        </body>
      </body>
      <!-- leg 4: middle-left -->
      <body name="leg_4_1" pos="0.0 0.075 0" euler="0 0 1.5708">
        <joint name="body_leg_4" axis="0 0 1"/>
        <inertial pos="0.028 0 0" mass="0.0199" diaginertia="6.158e-6 5.830e-6 5.830e-6"/>
        <geom name="leg_4_1" class="coxa"/>
        <body name="leg_4_2" pos="0.056 0 0">
          <joint name="leg_4_1_2" axis="0 1 0"/>
          <inertial pos="0.0405 0 0" mass="0.1872" diaginertia="3.154e-5 1.896e-4 1.972e-4"/>
          <geom name="leg_4_2" class="femur"/>
          <body name="leg_4_3" pos="0.081 0 0">
            <joint name="leg_4_2_3" axis="0 -1 0"/>
            <inertial pos="0.039 0 -0.03195" mass="0.0911" fullinertia="1.668e-4 1.605e-4 2.741e-5 0 9.703e-6 0"/>
            <geom name="leg_4_3_tibia" class="tibia"/>
            <geom name="leg_4_3_foot" class="foot"/>
          </body>
        </body>
      </body>
      <!-- leg 5: front-left -->
      <body name="leg_5_1" pos="0.093 0.053 0" euler="0 0 0.7854">
        <joint name="body_leg_5" axis="0 0 1"/>
        <inertial pos="0.028 0 0" mass="0.0199" diaginertia="6.158e-6 5.830e-6 5.830e-6"/>
        <geom name="leg_5_1" class="coxa"/>
        <body name="leg_5_2" pos="0.056 0 0">
          <joint name="leg_5_1_2" axis="0 1 0"/>
          <inertial pos="0.0405 0 0" mass="0.1872" diaginertia="3.154e-5 1.896e-4 1.972e-4"/>
          <geom name="leg_5_2" class="femur"/>
          <body name="leg_5_3" pos="0.081 0 0">
            <joint name="leg_5_2_3" axis="0 -1 0"/>
            <inertial pos="0.039 0 -0.03195" mass="0.0911" fullinertia="1.668e-4 1.605e-4 2.741e-5 0 9.703e-6 0"/>
            <geom name="leg_5_3_tibia" class="tibia"/>
            <geom name="leg_5_3_foot" class="foot"/>
          </body>
        </body>
      </body>    </body>
  </worldbody>

  <actuator>
    <position name="body_leg_0" joint="body_leg_0"/> <position name="leg_0_1_2" joint="leg_0_1_2"/> <position name="leg_0_2_3" joint="leg_0_2_3"/>
    <position name="body_leg_1" joint="body_leg_1"/> <position name="leg_1_1_2" joint="leg_1_1_2"/> <position name="leg_1_2_3" joint="leg_1_2_3"/>
    <position name="body_leg_2" joint="body_leg_2"/> <position name="leg_2_1_2" joint="leg_2_1_2"/> <position name="leg_2_2_3" joint="leg_2_2_3"/>
    <position name="body_leg_3" joint="body_leg_3"/> <position name="leg_3_1_2" joint="leg_3_1_2"/> <position name="leg_3_2_3" joint="leg_3_2_3"/>
    <position name="body_leg_4" joint="body_leg_4"/> <position name="leg_4_1_2" joint="leg_4_1_2"/> <position name="leg_4_2_3" joint="leg_4_2_3"/>
    <position name="body_leg_5" joint="body_leg_5"/> <position name="leg_5_1_2" joint="leg_5_1_2"/> <position name="leg_5_2_3" joint="leg_5_2_3"/>
  </actuator>

  <sensor>
    <contact name="contact_leg_0" body1="leg_0_3" data="found"/>
    <contact name="contact_leg_1" body1="leg_1_3" data="found"/>
    <contact name="contact_leg_2" body1="leg_2_3" data="found"/>
    <contact name="contact_leg_3" body1="leg_3_3" data="found"/>
    <contact name="contact_leg_4" body1="leg_4_3" data="found"/>
    <contact name="contact_leg_5" body1="leg_5_3" data="found"/>
  </sensor>
</mujoco>
