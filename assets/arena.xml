<mujoco model="dexdlo_arena">
  <!-- Scene-wide settings for every DexDLO task. The Menagerie hand's own
       <option> (elliptic cone, impratio 10) is removed when it is attached;
       what applies is decided here. The reasons and measurements are in
       BUILD_NOTES.md. -->
  <compiler angle="radian" autolimits="true" boundmass="1e-5" boundinertia="1e-11"/>
  <!-- 500 Hz physics (paper Fig. "Policy training": controller at 500 Hz).
       Solver settings chosen by measurement (BUILD_NOTES.md):
       ls_iterations 5 and islands off are the fastest settings that pass every check
       of tests/test_fidelity.py; one constraint island is the norm here, so island
       discovery is pure overhead. Elliptic cones and impratio 10 make the DLO creep on
       the palm (>1 mm/s at rest) and cost up to 1.5x; both together (the Menagerie
       hand's own option) diverge under random actions; ls_iterations 3 lets a fist
       lose the DLO. -->
  <option timestep="0.002" integrator="implicitfast" cone="pyramidal" impratio="1"
          solver="Newton" iterations="50" ls_iterations="5" noslip_iterations="0">
    <flag island="disable"/>
  </option>
  <size memory="8M"/>

  <visual>
    <global offwidth="1280" offheight="1280"/>
    <quality shadowsize="2048"/>
    <map znear="0.01"/>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.4 0.4 0.4" specular="0 0 0"/>
  </visual>

  <asset>
    <!-- Plain and light: the dark hand and the orange DLO stand out against
         them, and nothing in the background draws the eye (no texture). -->
    <texture name="skybox" type="skybox" builtin="gradient" rgb1="0.82 0.85 0.88"
             rgb2="0.6 0.63 0.66" width="256" height="1536"/>
    <material name="floor" rgba="0.46 0.46 0.45 1" specular="0" shininess="0" reflectance="0"/>
  </asset>

  <worldbody>
    <light name="key" pos="0.3 -0.6 1.6" dir="0 0.35 -1" directional="true" castshadow="true"/>
    <light name="fill" pos="0.3 0.8 1.2" dir="0 -0.5 -1" directional="true" castshadow="false"
           diffuse="0.3 0.3 0.3"/>
    <geom name="floor" type="plane" size="3 3 0.1" material="floor"/>
    <!-- Named cameras for rendering: fingers point +x, thumb side is -y.
         front (the default): close, from the little-finger side (+y), 37.5 deg
         down, looking along the DLO toward -y: the palm and fingertips span
         more than a third of the frame's width, and the goal of every task
         (the palm; the end-tip ball; the bend goal 0.5 m away, at every depth)
         is in view (tests/test_render.py). wide: from the fingertips, 45 deg
         down, the whole DLO. top: straight down, pulley included. side: from
         the thumb side, 25 deg down, for heights (the pull weight, the hanging
         DLO of bend). -->
    <camera name="front" pos="0.235 0.52 0.559" xyaxes="-0.985 -0.174 0 0.106 -0.6 0.793"
            fovy="30"/>
    <camera name="wide" pos="1.32 0 1.05" xyaxes="0 1 0 -0.707 0 0.707" fovy="62"/>
    <camera name="top" pos="0.22 -0.15 1.95" xyaxes="0 1 0 -1 0 0" fovy="50"/>
    <camera name="side" pos="0.3 -1.75 0.5" xyaxes="1 0 0 0 0.421 0.907" fovy="45"/>
  </worldbody>
</mujoco>
