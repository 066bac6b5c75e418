<!-- HRC/WarehouseCollect-v0: a Robobo-like two-wheeled robot in a 2 x 2 m arena with 7 green boxes.
     Units: metres, kilograms, seconds. Geom groups (0-2 are rendered, 0 and 4 ray-cast by the
     camera): 0 = the boxes, 1 = the robot, 2 = the floor and the walls' solid boxes, 4 = the
     walls' inner faces, 5 = boxes already approached.
     Collision bits: 1 = robot, 2 = floor and walls, 4 = boxes; boxes touch only the robot. -->
<mujoco model="warehouse_collect">
  <compiler angle="degree" autolimits="true"/>
  <!-- timestep: see WarehouseCollectEnv's docstring (largest stable and accurate step). -->
  <option timestep="0.02" integrator="implicitfast"/>

  <visual>
    <global offwidth="640" offheight="480"/>
    <headlight ambient="0.5 0.5 0.5" diffuse="0.5 0.5 0.5"/>
  </visual>

  <default>
    <geom contype="2" conaffinity="1" group="0" friction="1 0.005 0.0001"/>
    <default class="wall">
      <geom type="box" group="2" rgba="0.5 0.5 0.5 1"/>
    </default>
    <!-- What the camera rays see of a wall: its inner face as a plane (a ray test far cheaper than
         a box's). Ray tests treat a plane as the rectangle of its size: 4 m along the wall and
         the wall's 0.2 m height, from the floor up (each face's size names its vertical axis).
         Exact for this camera: its rays start below the wall tops and never rise. The floor is
         not ray-cast (it and "nothing" are one class to the camera): a ray that reaches the
         floor first passes under the faces' lower edge and hits nothing, as it would stop on
         the floor, and no box lies below the floor: one plane fewer per ray, the same classes
         (tests/test_warehouse_collect.py checks them against the solid walls and the floor).
         Opaque (rays skip transparent geoms), in group 4 (not rendered). -->
    <default class="wall_face">
      <geom type="plane" contype="0" conaffinity="0" group="4" rgba="0.5 0.5 0.5 1"/>
    </default>
    <default class="box">
      <geom type="box" contype="4" conaffinity="1" rgba="0.1 0.75 0.2 1"/>
    </default>
    <default class="robot">
      <geom contype="1" conaffinity="6" group="1"/>
    </default>
    <default class="ir">
      <site type="sphere" size="0.005" rgba="1 0 0 1" group="1"/>
    </default>
  </default>

  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" diffuse="0.6 0.6 0.6"/>
    <camera name="top" pos="0 0 3.2" xyaxes="1 0 0 0 1 0" fovy="40"/>
    <geom name="floor" type="plane" group="2" size="1.2 1.2 0.05" rgba="0.85 0.83 0.78 1"/>
    <geom name="wall_north" class="wall" pos="0 1.01 0.1" size="1.02 0.01 0.1"/>
    <geom name="wall_south" class="wall" pos="0 -1.01 0.1" size="1.02 0.01 0.1"/>
    <geom name="wall_east" class="wall" pos="1.01 0 0.1" size="0.01 1.0 0.1"/>
    <geom name="wall_west" class="wall" pos="-1.01 0 0.1" size="0.01 1.0 0.1"/>
    <geom name="face_north" class="wall_face" pos="0 1 0.1" zaxis="0 -1 0" size="2 0.1 0.1"/>
    <geom name="face_south" class="wall_face" pos="0 -1 0.1" zaxis="0 1 0" size="2 0.1 0.1"/>
    <geom name="face_east" class="wall_face" pos="1 0 0.1" zaxis="-1 0 0" size="0.1 2 0.1"/>
    <geom name="face_west" class="wall_face" pos="-1 0 0.1" zaxis="1 0 0" size="0.1 2 0.1"/>

    <!-- The 7 boxes: mocap bodies (kinematic), so an approached box is removed by moving it away.
         Positions and sizes are in WarehouseCollectEnv.BOXES; keep them in sync (a test checks). -->
    <body name="box0" mocap="true" pos="0.60 0.60 0.050"><geom name="box0" class="box" size="0.050 0.050 0.050"/></body>
    <body name="box1" mocap="true" pos="-0.60 0.65 0.040"><geom name="box1" class="box" size="0.040 0.040 0.040"/></body>
    <body name="box2" mocap="true" pos="0.05 0.25 0.060"><geom name="box2" class="box" size="0.060 0.060 0.060"/></body>
    <body name="box3" mocap="true" pos="-0.70 -0.20 0.045"><geom name="box3" class="box" size="0.045 0.045 0.045"/></body>
    <body name="box4" mocap="true" pos="0.70 -0.10 0.055"><geom name="box4" class="box" size="0.055 0.055 0.055"/></body>
    <body name="box5" mocap="true" pos="-0.25 -0.70 0.035"><geom name="box5" class="box" size="0.035 0.035 0.035"/></body>
    <body name="box6" mocap="true" pos="0.45 -0.65 0.070"><geom name="box6" class="box" size="0.070 0.070 0.070"/></body>

    <!-- The robot: chassis, two driven wheels (spheres: one contact each, they roll cleanly),
         two frictionless casters, 5 infrared sensors at the front and 3 at the back, and the
         phone camera on top, pitched 25 degrees down to see the floor and the walls. -->
    <body name="robot" pos="0 0 0.0" childclass="robot">
      <freejoint name="robot"/>
      <geom name="chassis" type="box" pos="0 0 0.05" size="0.07 0.045 0.025" mass="0.4" rgba="0.15 0.35 0.8 1"/>
      <geom name="caster_front" type="sphere" pos="0.055 0 0.01" size="0.01" mass="0.01" condim="1" priority="1" rgba="0.3 0.3 0.3 1"/>
      <geom name="caster_back" type="sphere" pos="-0.055 0 0.01" size="0.01" mass="0.01" condim="1" priority="1" rgba="0.3 0.3 0.3 1"/>
      <body name="wheel_left" pos="0 0.06 0.03">
        <joint name="wheel_left" type="hinge" axis="0 1 0" damping="0.0005" armature="0.0001"/>
        <geom name="wheel_left" type="sphere" size="0.03" mass="0.05" rgba="0.1 0.1 0.1 1"/>
      </body>
      <body name="wheel_right" pos="0 -0.06 0.03">
        <joint name="wheel_right" type="hinge" axis="0 1 0" damping="0.0005" armature="0.0001"/>
        <geom name="wheel_right" type="sphere" size="0.03" mass="0.05" rgba="0.1 0.1 0.1 1"/>
      </body>
      <!-- Infrared sensors: a rangefinder measures along its site's +z axis. -->
      <site name="ir_front_c" class="ir" pos="0.071 0 0.04" zaxis="1 0 0"/>
      <site name="ir_front_l" class="ir" pos="0.071 0.03 0.04" zaxis="0.866 0.5 0"/>
      <site name="ir_front_r" class="ir" pos="0.071 -0.03 0.04" zaxis="0.866 -0.5 0"/>
      <site name="ir_front_ll" class="ir" pos="0.065 0.046 0.04" zaxis="0.5 0.866 0"/>
      <site name="ir_front_rr" class="ir" pos="0.065 -0.046 0.04" zaxis="0.5 -0.866 0"/>
      <site name="ir_back_c" class="ir" pos="-0.071 0 0.04" zaxis="-1 0 0"/>
      <site name="ir_back_l" class="ir" pos="-0.071 0.03 0.04" zaxis="-0.866 0.5 0"/>
      <site name="ir_back_r" class="ir" pos="-0.071 -0.03 0.04" zaxis="-0.866 -0.5 0"/>
      <!-- Robobo's pan-tilt unit: two position-servoed hinges carrying the phone. The study keeps
           the pan at 0 and the tilt at 55 degrees (here: the camera's optical axis 25 degrees
           below the horizon, so it sees both the floor and the walls). The camera pose comes out
           of the physics, so the phone sways a little when the robot brakes or bumps. -->
      <body name="pan" pos="0.03 0 0.078">
        <joint name="pan" type="hinge" axis="0 0 1" range="-160 160" damping="0.02" armature="0.0005"/>
        <geom name="pan_base" type="cylinder" size="0.018 0.004" mass="0.03" rgba="0.2 0.2 0.2 1"/>
        <body name="tilt" pos="0 0 0.03">
          <joint name="tilt" type="hinge" axis="0 1 0" range="-30 80" damping="0.02" armature="0.0005"/>
          <geom name="phone" type="box" pos="0.012 0 0.035" size="0.004 0.035 0.04" euler="0 -25 0" mass="0.15" rgba="0.1 0.1 0.1 1"/>
          <!-- The phone camera looks along its -z axis; the camera rays use its frame. -->
          <camera name="robot" pos="0.02 0 0.042" xyaxes="0 -1 0 0.4226 0 0.9063" fovy="50"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- Wheel speed commands in rad/s; the env maps an action in [0, 1] onto this range. -->
    <velocity name="left" joint="wheel_left" kv="0.01" ctrlrange="-5.1 5.1" forcerange="-0.06 0.06"/>
    <velocity name="right" joint="wheel_right" kv="0.01" ctrlrange="-5.1 5.1" forcerange="-0.06 0.06"/>
    <!-- The pan-tilt servos hold their set points (ctrl stays 0: pan ahead, tilt at the study's setting). -->
    <position name="pan" joint="pan" kp="0.5" kv="0.02" ctrlrange="-2.8 2.8" forcerange="-0.3 0.3"/>
    <position name="tilt" joint="tilt" kp="0.5" kv="0.02" ctrlrange="-0.5 1.4" forcerange="-0.3 0.3"/>
  </actuator>

  <sensor>
    <rangefinder name="ir_front_c" site="ir_front_c" cutoff="0.2"/>
    <rangefinder name="ir_front_l" site="ir_front_l" cutoff="0.2"/>
    <rangefinder name="ir_front_r" site="ir_front_r" cutoff="0.2"/>
    <rangefinder name="ir_front_ll" site="ir_front_ll" cutoff="0.2"/>
    <rangefinder name="ir_front_rr" site="ir_front_rr" cutoff="0.2"/>
    <rangefinder name="ir_back_c" site="ir_back_c" cutoff="0.2"/>
    <rangefinder name="ir_back_l" site="ir_back_l" cutoff="0.2"/>
    <rangefinder name="ir_back_r" site="ir_back_r" cutoff="0.2"/>
  </sensor>
</mujoco>
