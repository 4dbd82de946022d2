<!--
  ContactForce-v0: the planar two-link rotational arm against a compliant wall of
  Tanner & Kyriakopoulos, "Position and Force Control by Reaction Compensation", §3.1,
  with the values that the paper leaves out fixed by shared/design.md §1.

  Frame: the arm moves in the vertical x-y plane, base at the origin, gravity along -y,
  both joints rotate about +z.  q1 is measured from +x, q2 is link 2 relative to link 1.

  The wall is the paper's massless, undamped, frictionless linear spring
  f = ke (x - x0) for x > x0, zero otherwise.  MuJoCo computes it inside its own step as the
  passive force of a spatial tendon from the tip site to an anchor site far out along +x
  (design.md §1): stiffness = ke, dead-band springlength = "L0 L1" with L0 the anchor's
  distance from the wall plane, so the spring acts only when the tendon is shorter than L0,
  i.e. when the tip is beyond the wall.  The tangential leak is |y - y_anchor| / L0 of the
  normal force (below 1e-5 of it here).  Nothing collides: every geom has contype 0.
  The environment moves the anchor and rewrites stiffness and L0 when the wall is randomized.
-->
<mujoco model="two_link_wall">
  <compiler angle="radian" autolimits="true"/>
  <!-- physics step 0.5 ms, half the 1 ms control period of design.md §1: the environment's
       inverse-dynamics servo runs at every physics step.  At 1 ms RK4 misses the reaction-
       compensation transient (overshoot 12.9 % against 2.7 % converged); 0.5 ms is within
       0.05 points of the converged value.  Gravity 9.81 m/s² along -y (design.md §1). -->
  <option timestep="0.0005" integrator="RK4" gravity="0 -9.81 0">
    <flag contact="disable"/>
  </option>

  <!-- fixed scene size: the far wall-spring anchor would otherwise make MuJoCo's automatic
       extent 1e5 m and push the near clipping plane past the arm -->
  <statistic extent="2" center="0.75 0.5 0"/>

  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>

  <default>
    <default class="link">
      <!-- design.md §1: no damping, friction, armature or limits by default -->
      <joint type="hinge" axis="0 0 1" damping="0" armature="0" frictionloss="0"/>
      <!-- visual only: mass and inertia come from the explicit <inertial> elements -->
      <geom type="capsule" size="0.03" contype="0" conaffinity="0" mass="0" rgba="0.25 0.45 0.75 1"/>
    </default>
  </default>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256" rgb1="0.8 0.8 0.8" rgb2="0.7 0.7 0.7"/>
    <material name="grid" texture="grid" texrepeat="8 8"/>
  </asset>

  <worldbody>
    <light name="key_light" pos="0.8 0.8 4" dir="0 0 -1" directional="true"/>
    <!-- framing camera: looks along -z at the arm's workspace and the wall -->
    <camera name="side_view" pos="0.75 0.55 4.2" xyaxes="1 0 0 0 1 0" fovy="45"/>
    <geom name="backdrop" type="plane" pos="0.75 0.5 -0.1" size="4 4 0.1" material="grid" contype="0" conaffinity="0"/>
    <geom name="base" type="cylinder" size="0.06 0.02" contype="0" conaffinity="0" mass="0" rgba="0.2 0.2 0.2 1"/>

    <!-- wall plane x = x0 = 1.2 m (paper §3.1); the box's face at x0 is the contact plane -->
    <geom name="wall" type="box" pos="1.225 0.5 0" size="0.025 1.2 0.05" contype="0" conaffinity="0" mass="0" rgba="0.55 0.35 0.2 0.6"/>
    <!-- anchor of the wall spring: L0 = 1e5 m out along the wall normal (+x), at the
         regulation scenario's contact height y = 0.886 m (paper §3.2) -->
    <site name="wall_anchor" pos="100001.2 0.886 0" size="0.01"/>

    <body name="link1" childclass="link">
      <joint name="shoulder"/>
      <!-- uniform slender rod, paper §3.1 / design.md §1: l1 = 1 m, m1 = 1 kg,
           centre of mass at mid-link, inertia about it m l^2 / 12 = 1/12 kg m^2 -->
      <inertial pos="0.5 0 0" mass="1.0" diaginertia="1e-6 0.0833333333333333 0.0833333333333333"/>
      <geom name="link1_geom" fromto="0 0 0 1 0 0"/>
      <body name="link2" pos="1 0 0">
        <joint name="elbow"/>
        <!-- l2 = 1 m, m2 = 1 kg, same rod model -->
        <inertial pos="0.5 0 0" mass="1.0" diaginertia="1e-6 0.0833333333333333 0.0833333333333333"/>
        <geom name="link2_geom" fromto="0 0 0 1 0 0" rgba="0.3 0.6 0.8 1"/>
        <!-- the end effector is the tip of link 2 (a point: contact starts exactly at x0) -->
        <site name="tip" pos="1 0 0" size="0.035" rgba="0.9 0.2 0.2 1"/>
      </body>
    </body>
  </worldbody>

  <tendon>
    <!-- the wall spring: ke = 150 N/m (paper §3.1); springlength = "L0 L1" is a dead-band,
         L0 = anchor distance from the wall plane, L1 far beyond any reachable length -->
    <spatial name="wall_spring" stiffness="150" damping="0" springlength="100000 300000" group="3">
      <site site="tip"/>
      <site site="wall_anchor"/>
    </spatial>
  </tendon>

  <actuator>
    <!-- ideal joint torque sources (N m); limits, when wanted, are applied by the environment -->
    <motor name="shoulder_motor" joint="shoulder" gear="1"/>
    <motor name="elbow_motor" joint="elbow" gear="1"/>
  </actuator>

  <sensor>
    <jointpos name="shoulder_pos" joint="shoulder"/>
    <jointpos name="elbow_pos" joint="elbow"/>
    <jointvel name="shoulder_vel" joint="shoulder"/>
    <jointvel name="elbow_vel" joint="elbow"/>
    <framepos name="tip_pos" objtype="site" objname="tip"/>
    <framelinvel name="tip_vel" objtype="site" objname="tip"/>
    <!-- the wall-spring length: the sensed force is ke (L0 - L)+ along the tendon -->
    <tendonpos name="wall_spring_length" tendon="wall_spring"/>
  </sensor>
</mujoco>
