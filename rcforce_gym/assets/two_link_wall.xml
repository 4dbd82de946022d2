<!--
  ContactForce-v0: the planar two-link rotational arm against a compliant wall of
  Tanner & Kyriakopoulos, "Position and Force Control by Reaction Compensation", §3.1,
  with the values that the paper leaves out fixed by docs/design.md §1.

  Frame: the arm moves in the vertical x-y plane, base at the origin, gravity along -y,
  both joints rotate about +z.  q1 is measured from +x, q2 is link 2 relative to link 1.

  The wall is the paper's massless, undamped, frictionless linear spring
  f = ke d for a penetration d > 0 of the tip beyond the wall plane, zero otherwise.  MuJoCo
  computes it inside its own step (at every RK4 stage) as the force of an actuator with a site
  transmission: site = the tip, refsite = the wall frame, gear along the frame's x axis (the wall
  normal, into the wall).  Its length is then exactly d = n . (p_tip - p_wall), its moment arm is
  n^T J_tip, and its force is affine in its length, bias = -ke d, clamped by forcerange to
  (-inf, 0]: the wall pushes back along -n with ke d when d > 0 and never pulls.  The force has no
  tangential part at all (a tendon to a far anchor has one of |y - y_anchor| / L0, docs/design.md §1),
  no mass and no contact solver.  Its control input has gain 0: nothing but the tip moves it.
  The environment moves and turns the wall frame, and sets ke, per simulation.
  Nothing collides: every geom has contype 0.
-->
<mujoco model="two_link_wall">
  <compiler angle="radian" autolimits="true"/>
  <!-- physics step 1 ms = the default control period, RK4: the convergence study in the README
       (benchmarks/convergence.py) puts RC overshoot within 0.01 points of the converged value at
       1 ms.  The environment sets the step from its control_frequency and physics_timestep.
       Gravity 9.81 m/s² along -y (docs/design.md §1).  Contacts and the constraint solver are off:
       the model has no contact, limit, friction-loss or equality constraint (turn constraint
       back on if you add joint limits or friction loss). -->
  <option timestep="0.001" integrator="RK4" gravity="0 -9.81 0">
    <flag contact="disable" constraint="disable"/>
  </option>

  <statistic extent="2" center="0.75 0.5 0"/>

  <visual>
    <global offwidth="640" offheight="480"/>
  </visual>

  <default>
    <default class="link">
      <!-- docs/design.md §1: no damping, friction, armature or limits by default -->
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

    <!-- the wall frame: origin on the wall plane x = x0 = 1.2 m (paper §3.1) at the height where
         the regulation scenario's tip meets it, x axis along the wall normal into the wall.
         The environment moves it (wall_position) and turns it about z (wall_normal_angle). -->
    <site name="wall_frame" pos="1.2 0.9544 0" size="0.01" rgba="0.55 0.35 0.2 0"/>
    <!-- visual slab behind the contact plane; the environment keeps it in the wall frame -->
    <geom name="wall" type="box" pos="1.225 0.9544 0" size="0.025 1.2 0.05" contype="0" conaffinity="0" mass="0" rgba="0.55 0.35 0.2 0.6"/>

    <body name="link1" childclass="link">
      <joint name="shoulder"/>
      <!-- uniform slender rod, paper §3.1 / docs/design.md §1: l1 = 1 m, m1 = 1 kg,
           centre of mass at mid-link, inertia about it m l^2 / 12 = 1/12 kg m^2 -->
      <inertial pos="0.5 0 0" mass="1.0" diaginertia="1e-6 0.0833333333333333 0.0833333333333333"/>
      <geom name="link1_geom" fromto="0 0 0 1 0 0"/>
      <body name="link2" pos="1 0 0">
        <joint name="elbow"/>
        <!-- l2 = 1 m, m2 = 1 kg, same rod model -->
        <inertial pos="0.5 0 0" mass="1.0" diaginertia="1e-6 0.0833333333333333 0.0833333333333333"/>
        <geom name="link2_geom" fromto="0 0 0 1 0 0" rgba="0.3 0.6 0.8 1"/>
        <!-- the end effector is the tip of link 2 (a point: contact starts exactly at the plane) -->
        <site name="tip" pos="1 0 0" size="0.035" rgba="0.9 0.2 0.2 1"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- ideal joint torque sources (N m); limits, when wanted, are applied by the environment -->
    <motor name="shoulder_motor" joint="shoulder" gear="1"/>
    <motor name="elbow_motor" joint="elbow" gear="1"/>
    <!-- the wall spring: ke = 150 N/m (paper §3.1) in biasprm[1] = -ke; length = penetration -->
    <general name="wall_spring" site="tip" refsite="wall_frame" gear="1 0 0 0 0 0"
             gaintype="fixed" gainprm="0" biastype="affine" biasprm="0 -150 0"
             forcelimited="true" forcerange="-1e12 0"/>
  </actuator>

  <sensor>
    <jointpos name="shoulder_pos" joint="shoulder"/>
    <jointpos name="elbow_pos" joint="elbow"/>
    <jointvel name="shoulder_vel" joint="shoulder"/>
    <jointvel name="elbow_vel" joint="elbow"/>
    <framepos name="tip_pos" objtype="site" objname="tip"/>
    <framelinvel name="tip_vel" objtype="site" objname="tip"/>
    <!-- the penetration d (m) of the tip beyond the wall plane: the wall force is ke d+ -->
    <actuatorpos name="wall_penetration" actuator="wall_spring"/>
  </sensor>
</mujoco>
