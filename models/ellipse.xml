<!-- Elliptical cylinder rolling on a plane, driven by a torque about its axis.

  Planar body: slide_x, slide_z and the hinge `roll` about +y (the cylinder axis). The body frame
  has the semi-major axis a along x and the semi-minor axis b along z, so roll = 0 rests on the
  semi-minor axis (center at height b) and roll = pi/2 stands on the semi-major axis.

  The values here are the paper's defaults (m 20 g, a 34 mm, b 26 mm, tau_max 1e-3 N m);
  mjcyl.model.load_model() sets m, a, b and tau_max through mujoco.MjSpec at load time.
  Contact parameters were chosen by scripts/validate_models.py (see docs/validation.md); both
  contact geoms use the class "contact" because MuJoCo mixes the solref/solimp of the two geoms.
-->
<mujoco model="elliptical_cylinder">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="0.0001" integrator="implicitfast" cone="pyramidal" gravity="0 0 -9.81"/>

  <visual>
    <global offwidth="1280" offheight="960"/>
    <!-- No multisampling offscreen: in software GL it costs half the frame rate. -->
    <quality shadowsize="2048" offsamples="0"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.5 0.5 0.5"/>
  </visual>

  <default>
    <default class="contact">
      <geom condim="3" friction="1 0 0" solref="0.0002 1" solimp="0.99 0.999 0.001 0.5 2"/>
    </default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1" mass="0"/>
    </default>
  </default>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" width="64" height="64"
             rgb1="0.93 0.95 0.98" rgb2="0.62 0.68 0.76"/>
    <!-- 1 cm squares: two checks per texture, 50 textures per meter. -->
    <texture name="grid" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.86 0.87 0.89" rgb2="0.8 0.81 0.84" mark="edge" markrgb="0.55 0.57 0.6"/>
    <material name="floor" texture="grid" texrepeat="50 50" texuniform="true"/>
    <material name="body" rgba="0.16 0.42 0.75 1" specular="0.3" shininess="0.4"/>
    <material name="stripe" rgba="0.98 0.78 0.1 1" emission="0.3"/>
    <!-- Unit 64-gon prism (radius 1, z in [-1, 1]); its scale (a, b, L/2) makes it elliptical. -->
    <mesh name="shell" builtin="cone" params="64 1" scale="0.034 0.026 0.02"/>
  </asset>

  <worldbody>
    <light name="key" pos="0.15 -0.4 0.6" dir="-0.2 0.6 -1" diffuse="0.7 0.7 0.7" castshadow="true"/>
    <geom name="floor" class="contact" type="plane" size="0 0 0.05" material="floor"/>

    <body name="cylinder">
      <joint name="slide_x" type="slide" axis="1 0 0"/>
      <joint name="slide_z" type="slide" axis="0 0 1"/>
      <joint name="roll" type="hinge" axis="0 1 0"/>
      <!-- Solid elliptic cylinder of length L = 40 mm; only the y entry (about the axis) acts. -->
      <inertial pos="0 0 0" mass="0.02" diaginertia="3.506e-06 9.16e-06 8.446e-06"/>
      <!-- Ellipsoid-plane contact is exact in the ellipse's plane (y = 0): the collision shape. -->
      <geom name="collision" class="contact" type="ellipsoid" size="0.034 0.02 0.026"
            group="3" rgba="0.9 0.2 0.2 0.3"/>
      <geom name="shell" class="visual" type="mesh" mesh="shell" euler="1.5707963267948966 0 0"
            material="body"/>
      <!-- Orientation stripe on the camera-side end face, from the center along +a. -->
      <geom name="stripe" class="visual" type="box" size="0.016 0.0004 0.0018"
            pos="0.017 -0.0202 0" material="stripe"/>
      <!-- Along the axis from the stripe's side, 0.3 m off, turned 20 degrees and lifted 7 so
           the curved side and the floor show. -->
      <camera name="side" mode="track" pos="-0.1018 -0.2798 0.0366"
              xyaxes="0.9397 -0.342 0 0.0417 0.1145 0.9925" fovy="25"/>
    </body>
  </worldbody>

  <actuator>
    <motor name="torque" joint="roll" gear="1" ctrlrange="-0.001 0.001"/>
  </actuator>
</mujoco>
