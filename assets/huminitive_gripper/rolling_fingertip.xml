<!--
  Rolling fingertip of the Huminitive gripper (paper section 3: "Planetary gears mechanisms in
  two of the fingers enable them to provide in-grasp manipulation"). A roller on a hinge (+z
  here), driven through a planetary gear. The scene builder
  (huminitive_env.scene_builder.build_pickplace_spec(..., rolling_fingertips=...)) puts one in
  the pad body of fingers 1 and 2, the hinge along the pad's tangential direction and the
  roller's innermost line on the pad's inner face (the plain pad's grasp geometry), and drives
  it with a rate-commanded position servo whose gains, rate range and torque limit are
  huminitive_env.params.RollerParams. Finger 3 keeps its plain pad: the pivot of the turn.

  The roller touches objects only through the scene builder's eq. 6 contact pairs (the pad
  pairs re-pointed to it); its touch site is a coaxial cylinder 1.5 mm proud of its surface,
  which the pad's touch sensor reads instead of the pad box. README.md derives the numbers.
-->
<mujoco model="huminitive_rolling_fingertip">
  <compiler angle="radian" autolimits="true"/>
  <default>
    <default class="roller">
      <!-- armature: reflected inertia of the planetary gear and motor [kg m^2]; the driven roller
           has no damping of its own (its servo damps it). -->
      <joint type="hinge" axis="0 0 1" damping="0" armature="2e-6"/>
      <!-- 6 mm radius, 24 mm long (the pad's height), 5 g (half the 10 g pad; the pad box keeps
           the rest, so the pad slides carry the same 10 g as without rollers). -->
      <geom type="cylinder" size="0.006 0.012" mass="0.005" contype="0" conaffinity="0" condim="4"
            rgba="0.85 0.45 0.30 1"/>
      <site type="cylinder" size="0.0075 0.0125" rgba="0 0 0 0" group="4"/>
    </default>
  </default>
  <worldbody>
    <body name="roller" childclass="roller">
      <joint name="roller"/>
      <geom name="roller"/>
      <site name="roller"/>
    </body>
  </worldbody>
</mujoco>
