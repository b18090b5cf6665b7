<mujoco model="iiwa_allegro">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false" balanceinertia="true" fusestatic="false"/>
  <default>
    <default class="collision">
      <geom group="3" contype="1" conaffinity="1"/>
    </default>
    <default class="visual">
      <geom group="1" contype="0" conaffinity="0"/>
    </default>
  </default>
  <asset>
    <mesh name="link_0" file="iiwa_allegro_meshes/arm/meshes/link_0.stl"/>
    <mesh name="link_0_1" file="iiwa_allegro_meshes/arm/meshes/link_0.obj"/>
    <mesh name="link_1" file="iiwa_allegro_meshes/arm/meshes/link_1.stl"/>
    <mesh name="link_1_1" file="iiwa_allegro_meshes/arm/meshes/link_1.obj"/>
    <mesh name="link_2" file="iiwa_allegro_meshes/arm/meshes/link_2.stl"/>
    <mesh name="link_2_1" file="iiwa_allegro_meshes/arm/meshes/link_2.obj"/>
    <mesh name="link_3" file="iiwa_allegro_meshes/arm/meshes/link_3.stl"/>
    <mesh name="link_3_1" file="iiwa_allegro_meshes/arm/meshes/link_3.obj"/>
    <mesh name="link_4" file="iiwa_allegro_meshes/arm/meshes/link_4.stl"/>
    <mesh name="link_4_1" file="iiwa_allegro_meshes/arm/meshes/link_4.obj"/>
    <mesh name="link_5" file="iiwa_allegro_meshes/arm/meshes/link_5.stl"/>
    <mesh name="link_5_1" file="iiwa_allegro_meshes/arm/meshes/link_5.obj"/>
    <mesh name="link_6" file="iiwa_allegro_meshes/arm/meshes/link_6.stl"/>
    <mesh name="link_6_1" file="iiwa_allegro_meshes/arm/meshes/link_6.obj"/>
    <mesh name="link_7" file="iiwa_allegro_meshes/arm/meshes/link_7.stl"/>
    <mesh name="link_7_1" file="iiwa_allegro_meshes/arm/meshes/link_7.obj"/>
  </asset>
  <worldbody>
    <body name="lbr_iiwa_link_0">
      <inertial pos="-0.1 0 0.07" mass="0" diaginertia="0.03 0.05 0.06" quat="0.5 -0.5 -0.5 -0.5"/>
      <geom name="lbr_iiwa_link_0_col0" class="collision" type="mesh" mesh="link_0"/>
      <geom name="lbr_iiwa_link_0_vis0" class="visual" type="mesh" mesh="link_0_1" rgba="0.2 0.2 0.2 1"/>
      <body name="lbr_iiwa_link_1" pos="0 0 0.1575">
        <joint name="lbr_iiwa_joint_1" type="hinge" axis="0 0 1" limited="true" range="-2.96705972839 2.96705972839" damping="0.5" armature="0.1"/>
        <inertial pos="0 -0.03 0.12" mass="4" diaginertia="0.02 0.09 0.1" quat="0.707106781186548 0 -0.707106781186548 0"/>
        <geom name="lbr_iiwa_link_1_col0" class="collision" type="mesh" mesh="link_1"/>
        <geom name="lbr_iiwa_link_1_vis0" class="visual" type="mesh" mesh="link_1_1" rgba="0.5 0.7 1 1"/>
        <body name="lbr_iiwa_link_2" pos="0 0 0.2025" quat="7.31230107720312e-14 7.31230107716731e-14 -0.707106781184816 -0.707106781188279">
          <joint name="lbr_iiwa_joint_2" type="hinge" axis="0 0 1" limited="true" range="-2.09439510239 2.09439510239" damping="0.5" armature="0.1"/>
          <inertial pos="0.0003 0.059 0.042" mass="4" diaginertia="0.018 0.044 0.05" quat="0.5 0.5 0.5 0.5"/>
          <geom name="lbr_iiwa_link_2_col0" class="collision" type="mesh" mesh="link_2"/>
          <geom name="lbr_iiwa_link_2_vis0" class="visual" type="mesh" mesh="link_2_1" rgba="0.5 0.7 1 1"/>
          <body name="lbr_iiwa_link_3" pos="0 0.2045 0" quat="7.31230107720312e-14 7.31230107716731e-14 -0.707106781184816 -0.707106781188279">
            <joint name="lbr_iiwa_joint_3" type="hinge" axis="0 0 1" limited="true" range="-2.96705972839 2.96705972839" damping="0.5" armature="0.1"/>
            <inertial pos="0 0.03 0.13" mass="3" diaginertia="0.01 0.075 0.08" quat="0.707106781186548 0 -0.707106781186548 0"/>
            <geom name="lbr_iiwa_link_3_col0" class="collision" type="mesh" mesh="link_3"/>
            <geom name="lbr_iiwa_link_3_vis0" class="visual" type="mesh" mesh="link_3_1" rgba="1 0.423529411765 0.0392156862745 1"/>
            <body name="lbr_iiwa_link_4" pos="0 0 0.2155" quat="0.707106781188279 0.707106781184816 0 0">
              <joint name="lbr_iiwa_joint_4" type="hinge" axis="0 0 1" limited="true" range="-2.09439510239 2.09439510239" damping="0.5" armature="0.1"/>
              <inertial pos="0 0.067 0.034" mass="2.7" diaginertia="0.01 0.029 0.03" quat="0.5 0.5 0.5 0.5"/>
              <geom name="lbr_iiwa_link_4_col0" class="collision" type="mesh" mesh="link_4"/>
              <geom name="lbr_iiwa_link_4_vis0" class="visual" type="mesh" mesh="link_4_1" rgba="0.5 0.7 1 1"/>
              <body name="lbr_iiwa_link_5" pos="0 0.1845 0" quat="7.31230107720312e-14 -7.31230107716731e-14 -0.707106781188279 -0.707106781184816">
                <joint name="lbr_iiwa_joint_5" type="hinge" axis="0 0 1" limited="true" range="-2.96705972839 2.96705972839" damping="0.5" armature="0.05"/>
                <inertial pos="0.0001 0.021 0.076" mass="1.7" diaginertia="0.005 0.018 0.02" quat="0.707106781186548 0 -0.707106781186548 0"/>
                <geom name="lbr_iiwa_link_5_col0" class="collision" type="mesh" mesh="link_5"/>
                <geom name="lbr_iiwa_link_5_vis0" class="visual" type="mesh" mesh="link_5_1" rgba="0.5 0.7 1 1"/>
                <body name="lbr_iiwa_link_6" pos="0 0 0.2155" quat="0.707106781188279 0.707106781184816 0 0">
                  <joint name="lbr_iiwa_joint_6" type="hinge" axis="0 0 1" limited="true" range="-2.09439510239 2.09439510239" damping="0.5" armature="0.05"/>
                  <inertial pos="0 0.0006 0.0004" mass="1.8" diaginertia="0.0036 0.0047 0.005" quat="0.5 0.5 0.5 0.5"/>
                  <geom name="lbr_iiwa_link_6_col0" class="collision" type="mesh" mesh="link_6"/>
                  <geom name="lbr_iiwa_link_6_vis0" class="visual" type="mesh" mesh="link_6_1" rgba="1 0.423529411765 0.0392156862745 1"/>
                  <body name="lbr_iiwa_link_7" pos="0 0.081 0" quat="7.31230107720312e-14 -7.31230107716731e-14 -0.707106781188279 -0.707106781184816">
                    <joint name="lbr_iiwa_joint_7" type="hinge" axis="0 0 1" limited="true" range="-3.05432619099 3.05432619099" damping="0.5" armature="0.05"/>
                    <inertial pos="0 0 0.02" mass="0.3" diaginertia="0.001 0.001 0.001"/>
                    <geom name="lbr_iiwa_link_7_col0" class="collision" type="mesh" mesh="link_7"/>
                    <geom name="lbr_iiwa_link_7_vis0" class="visual" type="mesh" mesh="link_7_1" rgba="0.2 0.2 0.2 1"/>
                    <body name="allegro_mount" pos="0 0 0.045">
                      <inertial pos="0 0 0.006" mass="0.1" diaginertia="5.1825e-05 5.1825e-05 0.00010125"/>
                      <geom name="allegro_mount_col0" class="collision" type="cylinder" size="0.045 0.006" pos="0 0 0.006"/>
                      <geom name="allegro_mount_vis0" class="visual" type="cylinder" size="0.045 0.006" pos="0 0 0.006" rgba="0.2 0.2 0.2 1"/>
                      <body name="allegro_palm" pos="0 0 0.107">
                        <inertial pos="-0.0093 0 -0.0475" mass="0.56" diaginertia="0.00049884987 0.00067356987 0.0010170533" quat="0.5 0.5 0.5 0.5"/>
                        <geom name="allegro_palm_col0" class="collision" type="box" size="0.0204 0.0565 0.0475" pos="-0.0093 0 -0.0475"/>
                        <geom name="allegro_palm_vis0" class="visual" type="box" size="0.0204 0.0565 0.0475" pos="-0.0093 0 -0.0475" rgba="0.2 0.2 0.2 1"/>
                        <site name="palm" pos="0.0111 0 -0.045" size="0.01" quat="0 0.707106781186548 0 0.707106781186548" group="4"/>
                        <site name="kp0" pos="0.0111 0.03 -0.02" size="0.005" group="4"/>
                        <site name="kp1" pos="0.0111 -0.03 -0.02" size="0.005" group="4"/>
                        <site name="kp2" pos="0.0111 0.03 -0.065" size="0.005" group="4"/>
                        <site name="kp3" pos="0.0111 -0.03 -0.065" size="0.005" group="4"/>
                        <body name="index_link0" pos="0 0.0435 -0.001542" quat="0.999048221638557 -0.0436193860667149 0 0">
                          <joint name="index_joint0" type="hinge" axis="0 0 1" limited="true" range="-0.47 0.47" armature="0.0001"/>
                          <inertial pos="0 0 0.0082" mass="0.0119" diaginertia="6.4767733e-07 1.0166666e-06 1.1309066e-06" quat="0 0.707106781186548 0.707106781186548 0"/>
                          <geom name="index_link0_col0" class="collision" type="box" size="0.0098 0.01375 0.0082" pos="0 0 0.0082"/>
                          <geom name="index_link0_vis0" class="visual" type="box" size="0.0098 0.01375 0.0082" pos="0 0 0.0082" rgba="0.2 0.2 0.2 1"/>
                          <body name="index_link1" pos="0 0 0.0164">
                            <joint name="index_joint1" type="hinge" axis="0 1 0" limited="true" range="-0.196 1.61" armature="0.0001"/>
                            <inertial pos="0 0 0.027" mass="0.065" diaginertia="6.1772208e-06 1.7875867e-05 1.9891354e-05" quat="0.707106781186548 0 -0.707106781186548 0"/>
                            <geom name="index_link1_col0" class="collision" type="box" size="0.0098 0.01375 0.027" pos="0 0 0.027"/>
                            <geom name="index_link1_vis0" class="visual" type="box" size="0.0098 0.01375 0.027" pos="0 0 0.027" rgba="0.2 0.2 0.2 1"/>
                            <site name="kp4" pos="0.0098 0 0.027" size="0.005" group="4"/>
                            <body name="index_link2" pos="0 0 0.054">
                              <joint name="index_joint2" type="hinge" axis="0 1 0" limited="true" range="-0.174 1.709" armature="0.0001"/>
                              <inertial pos="0 0 0.0192" mass="0.0355" diaginertia="3.3737129e-06 5.4987133e-06 6.5994796e-06" quat="0.707106781186548 0 -0.707106781186548 0"/>
                              <geom name="index_link2_col0" class="collision" type="box" size="0.0098 0.01375 0.0192" pos="0 0 0.0192"/>
                              <geom name="index_link2_vis0" class="visual" type="box" size="0.0098 0.01375 0.0192" pos="0 0 0.0192" rgba="0.2 0.2 0.2 1"/>
                              <site name="kp5" pos="0.0098 0 0.0192" size="0.005" group="4"/>
                              <body name="index_link3" pos="0 0 0.0384">
                                <joint name="index_joint3" type="hinge" axis="0 1 0" limited="true" range="-0.227 1.618" armature="0.0001"/>
                                <inertial pos="0 0 0.01335" mass="0.0096" diaginertia="8.7764e-07 9.12328e-07 1.175312e-06" quat="0.5 0.5 0.5 0.5"/>
                                <geom name="index_link3_col0" class="collision" type="box" size="0.0098 0.01375 0.01335" pos="0 0 0.01335"/>
                                <geom name="index_link3_vis0" class="visual" type="box" size="0.0098 0.01375 0.01335" pos="0 0 0.01335" rgba="0.2 0.2 0.2 1"/>
                                <body name="index_tip" pos="0 0 0.0267">
                                  <inertial pos="0 0 0" mass="0.0168" diaginertia="9.6768e-07 9.6768e-07 9.6768e-07"/>
                                  <geom name="index_tip_col0" class="collision" type="sphere" size="0.012"/>
                                  <geom name="index_tip_vis0" class="visual" type="sphere" size="0.012" rgba="0.9 0.9 0.9 1"/>
                                  <site name="kp6" pos="0.0084852814 0 0.0084852814" size="0.005" group="4"/>
                                </body>
                              </body>
                            </body>
                          </body>
                        </body>
                        <body name="middle_link0" pos="0 0 0.0007">
                          <joint name="middle_joint0" type="hinge" axis="0 0 1" limited="true" range="-0.47 0.47" armature="0.0001"/>
                          <inertial pos="0 0 0.0082" mass="0.0119" diaginertia="6.4767733e-07 1.0166666e-06 1.1309066e-06" quat="0 0.707106781186548 0.707106781186548 0"/>
                          <geom name="middle_link0_col0" class="collision" type="box" size="0.0098 0.01375 0.0082" pos="0 0 0.0082"/>
                          <geom name="middle_link0_vis0" class="visual" type="box" size="0.0098 0.01375 0.0082" pos="0 0 0.0082" rgba="0.2 0.2 0.2 1"/>
                          <body name="middle_link1" pos="0 0 0.0164">
                            <joint name="middle_joint1" type="hinge" axis="0 1 0" limited="true" range="-0.196 1.61" armature="0.0001"/>
                            <inertial pos="0 0 0.027" mass="0.065" diaginertia="6.1772208e-06 1.7875867e-05 1.9891354e-05" quat="0.707106781186548 0 -0.707106781186548 0"/>
                            <geom name="middle_link1_col0" class="collision" type="box" size="0.0098 0.01375 0.027" pos="0 0 0.027"/>
                            <geom name="middle_link1_vis0" class="visual" type="box" size="0.0098 0.01375 0.027" pos="0 0 0.027" rgba="0.2 0.2 0.2 1"/>
                            <site name="kp7" pos="0.0098 0 0.027" size="0.005" group="4"/>
                            <body name="middle_link2" pos="0 0 0.054">
                              <joint name="middle_joint2" type="hinge" axis="0 1 0" limited="true" range="-0.174 1.709" armature="0.0001"/>
                              <inertial pos="0 0 0.0192" mass="0.0355" diaginertia="3.3737129e-06 5.4987133e-06 6.5994796e-06" quat="0.707106781186548 0 -0.707106781186548 0"/>
                              <geom name="middle_link2_col0" class="collision" type="box" size="0.0098 0.01375 0.0192" pos="0 0 0.0192"/>
                              <geom name="middle_link2_vis0" class="visual" type="box" size="0.0098 0.01375 0.0192" pos="0 0 0.0192" rgba="0.2 0.2 0.2 1"/>
                              <site name="kp8" pos="0.0098 0 0.0192" size="0.005" group="4"/>
                              <body name="middle_link3" pos="0 0 0.0384">
                                <joint name="middle_joint3" type="hinge" axis="0 1 0" limited="true" range="-0.227 1.618" armature="0.0001"/>
                                <inertial pos="0 0 0.01335" mass="0.0096" diaginertia="8.7764e-07 9.12328e-07 1.175312e-06" quat="0.5 0.5 0.5 0.5"/>
                                <geom name="middle_link3_col0" class="collision" type="box" size="0.0098 0.01375 0.01335" pos="0 0 0.01335"/>
                                <geom name="middle_link3_vis0" class="visual" type="box" size="0.0098 0.01375 0.01335" pos="0 0 0.01335" rgba="0.2 0.2 0.2 1"/>
                                <body name="middle_tip" pos="0 0 0.0267">
                                  <inertial pos="0 0 0" mass="0.0168" diaginertia="9.6768e-07 9.6768e-07 9.6768e-07"/>
                                  <geom name="middle_tip_col0" class="collision" type="sphere" size="0.012"/>
                                  <geom name="middle_tip_vis0" class="visual" type="sphere" size="0.012" rgba="0.9 0.9 0.9 1"/>
                                  <site name="kp9" pos="0.0084852814 0 0.0084852814" size="0.005" group="4"/>
                                </body>
                              </body>
                            </body>
                          </body>
                        </body>
                        <body name="ring_link0" pos="0 -0.0435 -0.001542" quat="0.999048221638557 0.0436193860667149 0 0">
                          <joint name="ring_joint0" type="hinge" axis="0 0 1" limited="true" range="-0.47 0.47" armature="0.0001"/>
                          <inertial pos="0 0 0.0082" mass="0.0119" diaginertia="6.4767733e-07 1.0166666e-06 1.1309066e-06" quat="0 0.707106781186548 0.707106781186548 0"/>
                          <geom name="ring_link0_col0" class="collision" type="box" size="0.0098 0.01375 0.0082" pos="0 0 0.0082"/>
                          <geom name="ring_link0_vis0" class="visual" type="box" size="0.0098 0.01375 0.0082" pos="0 0 0.0082" rgba="0.2 0.2 0.2 1"/>
                          <body name="ring_link1" pos="0 0 0.0164">
                            <joint name="ring_joint1" type="hinge" axis="0 1 0" limited="true" range="-0.196 1.61" armature="0.0001"/>
                            <inertial pos="0 0 0.027" mass="0.065" diaginertia="6.1772208e-06 1.7875867e-05 1.9891354e-05" quat="0.707106781186548 0 -0.707106781186548 0"/>
                            <geom name="ring_link1_col0" class="collision" type="box" size="0.0098 0.01375 0.027" pos="0 0 0.027"/>
                            <geom name="ring_link1_vis0" class="visual" type="box" size="0.0098 0.01375 0.027" pos="0 0 0.027" rgba="0.2 0.2 0.2 1"/>
                            <site name="kp10" pos="0.0098 0 0.027" size="0.005" group="4"/>
                            <body name="ring_link2" pos="0 0 0.054">
                              <joint name="ring_joint2" type="hinge" axis="0 1 0" limited="true" range="-0.174 1.709" armature="0.0001"/>
                              <inertial pos="0 0 0.0192" mass="0.0355" diaginertia="3.3737129e-06 5.4987133e-06 6.5994796e-06" quat="0.707106781186548 0 -0.707106781186548 0"/>
                              <geom name="ring_link2_col0" class="collision" type="box" size="0.0098 0.01375 0.0192" pos="0 0 0.0192"/>
                              <geom name="ring_link2_vis0" class="visual" type="box" size="0.0098 0.01375 0.0192" pos="0 0 0.0192" rgba="0.2 0.2 0.2 1"/>
                              <site name="kp11" pos="0.0098 0 0.0192" size="0.005" group="4"/>
                              <body name="ring_link3" pos="0 0 0.0384">
                                <joint name="ring_joint3" type="hinge" axis="0 1 0" limited="true" range="-0.227 1.618" armature="0.0001"/>
                                <inertial pos="0 0 0.01335" mass="0.0096" diaginertia="8.7764e-07 9.12328e-07 1.175312e-06" quat="0.5 0.5 0.5 0.5"/>
                                <geom name="ring_link3_col0" class="collision" type="box" size="0.0098 0.01375 0.01335" pos="0 0 0.01335"/>
                                <geom name="ring_link3_vis0" class="visual" type="box" size="0.0098 0.01375 0.01335" pos="0 0 0.01335" rgba="0.2 0.2 0.2 1"/>
                                <body name="ring_tip" pos="0 0 0.0267">
                                  <inertial pos="0 0 0" mass="0.0168" diaginertia="9.6768e-07 9.6768e-07 9.6768e-07"/>
                                  <geom name="ring_tip_col0" class="collision" type="sphere" size="0.012"/>
                                  <geom name="ring_tip_vis0" class="visual" type="sphere" size="0.012" rgba="0.9 0.9 0.9 1"/>
                                  <site name="kp12" pos="0.0084852814 0 0.0084852814" size="0.005" group="4"/>
                                </body>
                              </body>
                            </body>
                          </body>
                        </body>
                        <body name="thumb_link0" pos="-0.0182 0.019333 -0.045987" quat="0.477714420743942 -0.521333800022227 -0.521333813991313 -0.477714407943633">
                          <joint name="thumb_joint0" type="hinge" axis="-1 0 0" limited="true" range="0.263 1.396" armature="0.0001"/>
                          <inertial pos="-0.0179 0.009 0.0145" mass="0.0176" diaginertia="3.5752053e-06 4.7318333e-06 4.9161053e-06" quat="0.5 -0.5 -0.5 -0.5"/>
                          <geom name="thumb_link0_col0" class="collision" type="box" size="0.0179 0.017 0.02275" pos="-0.0179 0.009 0.0145"/>
                          <geom name="thumb_link0_vis0" class="visual" type="box" size="0.0179 0.017 0.02275" pos="-0.0179 0.009 0.0145" rgba="0.2 0.2 0.2 1"/>
                          <body name="thumb_link1" pos="-0.027 0.005 0.0399">
                            <joint name="thumb_joint1" type="hinge" axis="0 0 1" limited="true" range="-0.105 1.163" armature="0.0001"/>
                            <inertial pos="0 0 0.00885" mass="0.0119" diaginertia="6.9163792e-07 1.0606272e-06 1.1309066e-06" quat="0 0.707106781186548 0.707106781186548 0"/>
                            <geom name="thumb_link1_col0" class="collision" type="box" size="0.0098 0.01375 0.00885" pos="0 0 0.00885"/>
                            <geom name="thumb_link1_vis0" class="visual" type="box" size="0.0098 0.01375 0.00885" pos="0 0 0.00885" rgba="0.2 0.2 0.2 1"/>
                            <body name="thumb_link2" pos="0 0 0.0177">
                              <joint name="thumb_joint2" type="hinge" axis="0 1 0" limited="true" range="-0.189 1.644" armature="0.0001"/>
                              <inertial pos="0 0 0.0257" mass="0.038" diaginertia="3.6112983e-06 9.5827133e-06 1.0760998e-05" quat="0.707106781186548 0 -0.707106781186548 0"/>
                              <geom name="thumb_link2_col0" class="collision" type="box" size="0.0098 0.01375 0.0257" pos="0 0 0.0257"/>
                              <geom name="thumb_link2_vis0" class="visual" type="box" size="0.0098 0.01375 0.0257" pos="0 0 0.0257" rgba="0.2 0.2 0.2 1"/>
                              <site name="kp13" pos="0.0098 0 0.0257" size="0.005" group="4"/>
                              <body name="thumb_link3" pos="0 0 0.0514">
                                <joint name="thumb_joint3" type="hinge" axis="0 1 0" limited="true" range="-0.162 1.719" armature="0.0001"/>
                                <inertial pos="0 0 0.02115" mass="0.0388" diaginertia="3.6873257e-06 7.0274883e-06 8.2305793e-06" quat="0.707106781186548 0 -0.707106781186548 0"/>
                                <geom name="thumb_link3_col0" class="collision" type="box" size="0.0098 0.01375 0.02115" pos="0 0 0.02115"/>
                                <geom name="thumb_link3_vis0" class="visual" type="box" size="0.0098 0.01375 0.02115" pos="0 0 0.02115" rgba="0.2 0.2 0.2 1"/>
                                <site name="kp14" pos="0.0098 0 0.02115" size="0.005" group="4"/>
                                <body name="thumb_tip" pos="0 0 0.0423">
                                  <inertial pos="0 0 0" mass="0.0168" diaginertia="9.6768e-07 9.6768e-07 9.6768e-07"/>
                                  <geom name="thumb_tip_col0" class="collision" type="sphere" size="0.012"/>
                                  <geom name="thumb_tip_vis0" class="visual" type="sphere" size="0.012" rgba="0.9 0.9 0.9 1"/>
                                  <site name="kp15" pos="0.0084852814 0 0.0084852814" size="0.005" group="4"/>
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
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <contact>
    <exclude name="x_lbr_iiwa_link_0__lbr_iiwa_link_1" body1="lbr_iiwa_link_0" body2="lbr_iiwa_link_1"/>
    <exclude name="x_lbr_iiwa_link_1__lbr_iiwa_link_2" body1="lbr_iiwa_link_1" body2="lbr_iiwa_link_2"/>
    <exclude name="x_lbr_iiwa_link_2__lbr_iiwa_link_3" body1="lbr_iiwa_link_2" body2="lbr_iiwa_link_3"/>
    <exclude name="x_lbr_iiwa_link_3__lbr_iiwa_link_4" body1="lbr_iiwa_link_3" body2="lbr_iiwa_link_4"/>
    <exclude name="x_lbr_iiwa_link_4__lbr_iiwa_link_5" body1="lbr_iiwa_link_4" body2="lbr_iiwa_link_5"/>
    <exclude name="x_lbr_iiwa_link_5__lbr_iiwa_link_6" body1="lbr_iiwa_link_5" body2="lbr_iiwa_link_6"/>
    <exclude name="x_lbr_iiwa_link_6__lbr_iiwa_link_7" body1="lbr_iiwa_link_6" body2="lbr_iiwa_link_7"/>
    <exclude name="x_lbr_iiwa_link_6__allegro_mount" body1="lbr_iiwa_link_6" body2="allegro_mount"/>
    <exclude name="x_lbr_iiwa_link_6__allegro_palm" body1="lbr_iiwa_link_6" body2="allegro_palm"/>
    <exclude name="x_lbr_iiwa_link_7__allegro_mount" body1="lbr_iiwa_link_7" body2="allegro_mount"/>
    <exclude name="x_lbr_iiwa_link_7__allegro_palm" body1="lbr_iiwa_link_7" body2="allegro_palm"/>
    <exclude name="x_allegro_mount__allegro_palm" body1="allegro_mount" body2="allegro_palm"/>
    <exclude name="x_lbr_iiwa_link_7__index_link0" body1="lbr_iiwa_link_7" body2="index_link0"/>
    <exclude name="x_allegro_mount__index_link0" body1="allegro_mount" body2="index_link0"/>
    <exclude name="x_allegro_palm__index_link0" body1="allegro_palm" body2="index_link0"/>
    <exclude name="x_index_link0__index_link1" body1="index_link0" body2="index_link1"/>
    <exclude name="x_index_link1__index_link2" body1="index_link1" body2="index_link2"/>
    <exclude name="x_index_link2__index_link3" body1="index_link2" body2="index_link3"/>
    <exclude name="x_index_link2__index_tip" body1="index_link2" body2="index_tip"/>
    <exclude name="x_index_link3__index_tip" body1="index_link3" body2="index_tip"/>
    <exclude name="x_lbr_iiwa_link_7__middle_link0" body1="lbr_iiwa_link_7" body2="middle_link0"/>
    <exclude name="x_allegro_mount__middle_link0" body1="allegro_mount" body2="middle_link0"/>
    <exclude name="x_allegro_palm__middle_link0" body1="allegro_palm" body2="middle_link0"/>
    <exclude name="x_middle_link0__middle_link1" body1="middle_link0" body2="middle_link1"/>
    <exclude name="x_middle_link1__middle_link2" body1="middle_link1" body2="middle_link2"/>
    <exclude name="x_middle_link2__middle_link3" body1="middle_link2" body2="middle_link3"/>
    <exclude name="x_middle_link2__middle_tip" body1="middle_link2" body2="middle_tip"/>
    <exclude name="x_middle_link3__middle_tip" body1="middle_link3" body2="middle_tip"/>
    <exclude name="x_lbr_iiwa_link_7__ring_link0" body1="lbr_iiwa_link_7" body2="ring_link0"/>
    <exclude name="x_allegro_mount__ring_link0" body1="allegro_mount" body2="ring_link0"/>
    <exclude name="x_allegro_palm__ring_link0" body1="allegro_palm" body2="ring_link0"/>
    <exclude name="x_ring_link0__ring_link1" body1="ring_link0" body2="ring_link1"/>
    <exclude name="x_ring_link1__ring_link2" body1="ring_link1" body2="ring_link2"/>
    <exclude name="x_ring_link2__ring_link3" body1="ring_link2" body2="ring_link3"/>
    <exclude name="x_ring_link2__ring_tip" body1="ring_link2" body2="ring_tip"/>
    <exclude name="x_ring_link3__ring_tip" body1="ring_link3" body2="ring_tip"/>
    <exclude name="x_lbr_iiwa_link_7__thumb_link0" body1="lbr_iiwa_link_7" body2="thumb_link0"/>
    <exclude name="x_allegro_mount__thumb_link0" body1="allegro_mount" body2="thumb_link0"/>
    <exclude name="x_allegro_palm__thumb_link0" body1="allegro_palm" body2="thumb_link0"/>
    <exclude name="x_thumb_link0__thumb_link1" body1="thumb_link0" body2="thumb_link1"/>
    <exclude name="x_thumb_link1__thumb_link2" body1="thumb_link1" body2="thumb_link2"/>
    <exclude name="x_thumb_link2__thumb_link3" body1="thumb_link2" body2="thumb_link3"/>
    <exclude name="x_thumb_link2__thumb_tip" body1="thumb_link2" body2="thumb_tip"/>
    <exclude name="x_thumb_link3__thumb_tip" body1="thumb_link3" body2="thumb_tip"/>
    <exclude name="x_allegro_palm__index_link1" body1="allegro_palm" body2="index_link1"/>
    <exclude name="x_allegro_palm__middle_link1" body1="allegro_palm" body2="middle_link1"/>
    <exclude name="x_allegro_palm__ring_link1" body1="allegro_palm" body2="ring_link1"/>
    <exclude name="x_allegro_palm__thumb_link1" body1="allegro_palm" body2="thumb_link1"/>
    <exclude name="x_allegro_palm__thumb_link2" body1="allegro_palm" body2="thumb_link2"/>
    <exclude name="x_index_link0__middle_link0" body1="index_link0" body2="middle_link0"/>
    <exclude name="x_middle_link0__ring_link0" body1="middle_link0" body2="ring_link0"/>
    <exclude name="x_lbr_iiwa_link_5__lbr_iiwa_link_7" body1="lbr_iiwa_link_5" body2="lbr_iiwa_link_7"/>
  </contact>
  <actuator>
    <position name="act_lbr_iiwa_joint_1" joint="lbr_iiwa_joint_1" kp="2130" kv="150" ctrllimited="true" ctrlrange="-2.96705972839 2.96705972839" forcelimited="true" forcerange="-320 320"/>
    <position name="act_lbr_iiwa_joint_2" joint="lbr_iiwa_joint_2" kp="2130" kv="149" ctrllimited="true" ctrlrange="-2.09439510239 2.09439510239" forcelimited="true" forcerange="-320 320"/>
    <position name="act_lbr_iiwa_joint_3" joint="lbr_iiwa_joint_3" kp="1170" kv="61.2" ctrllimited="true" ctrlrange="-2.96705972839 2.96705972839" forcelimited="true" forcerange="-176 176"/>
    <position name="act_lbr_iiwa_joint_4" joint="lbr_iiwa_joint_4" kp="1170" kv="60.9" ctrllimited="true" ctrlrange="-2.09439510239 2.09439510239" forcelimited="true" forcerange="-176 176"/>
    <position name="act_lbr_iiwa_joint_5" joint="lbr_iiwa_joint_5" kp="730" kv="19.3" ctrllimited="true" ctrlrange="-2.96705972839 2.96705972839" forcelimited="true" forcerange="-110 110"/>
    <position name="act_lbr_iiwa_joint_6" joint="lbr_iiwa_joint_6" kp="270" kv="11.6" ctrllimited="true" ctrlrange="-2.09439510239 2.09439510239" forcelimited="true" forcerange="-40 40"/>
    <position name="act_lbr_iiwa_joint_7" joint="lbr_iiwa_joint_7" kp="270" kv="7.63" ctrllimited="true" ctrlrange="-3.05432619099 3.05432619099" forcelimited="true" forcerange="-40 40"/>
    <position name="act_index_joint0" joint="index_joint0" kp="3" kv="0.0415" ctrllimited="true" ctrlrange="-0.47 0.47" forcelimited="true" forcerange="-0.7 0.7"/>
    <position name="act_index_joint1" joint="index_joint1" kp="3" kv="0.0919" ctrllimited="true" ctrlrange="-0.196 1.61" forcelimited="true" forcerange="-0.7 0.7"/>
    <position name="act_index_joint2" joint="index_joint2" kp="2" kv="0.0417" ctrllimited="true" ctrlrange="-0.174 1.709" forcelimited="true" forcerange="-0.7 0.7"/>
    <position name="act_index_joint3" joint="index_joint3" kp="1.5" kv="0.0263" ctrllimited="true" ctrlrange="-0.227 1.618" forcelimited="true" forcerange="-0.7 0.7"/>
    <position name="act_middle_joint0" joint="middle_joint0" kp="3" kv="0.0415" ctrllimited="true" ctrlrange="-0.47 0.47" forcelimited="true" forcerange="-0.7 0.7"/>
    <position name="act_middle_joint1" joint="middle_joint1" kp="3" kv="0.0919" ctrllimited="true" ctrlrange="-0.196 1.61" forcelimited="true" forcerange="-0.7 0.7"/>
    <position name="act_middle_joint2" joint="middle_joint2" kp="2" kv="0.0417" ctrllimited="true" ctrlrange="-0.174 1.709" forcelimited="true" forcerange="-0.7 0.7"/>
    <position name="act_middle_joint3" joint="middle_joint3" kp="1.5" kv="0.0263" ctrllimited="true" ctrlrange="-0.227 1.618" forcelimited="true" forcerange="-0.7 0.7"/>
    <position name="act_ring_joint0" joint="ring_joint0" kp="3" kv="0.0415" ctrllimited="true" ctrlrange="-0.47 0.47" forcelimited="true" forcerange="-0.7 0.7"/>
    <position name="act_ring_joint1" joint="ring_joint1" kp="3" kv="0.0919" ctrllimited="true" ctrlrange="-0.196 1.61" forcelimited="true" forcerange="-0.7 0.7"/>
    <position name="act_ring_joint2" joint="ring_joint2" kp="2" kv="0.0417" ctrllimited="true" ctrlrange="-0.174 1.709" forcelimited="true" forcerange="-0.7 0.7"/>
    <position name="act_ring_joint3" joint="ring_joint3" kp="1.5" kv="0.0263" ctrllimited="true" ctrlrange="-0.227 1.618" forcelimited="true" forcerange="-0.7 0.7"/>
    <position name="act_thumb_joint0" joint="thumb_joint0" kp="3" kv="0.132" ctrllimited="true" ctrlrange="0.263 1.396" forcelimited="true" forcerange="-0.7 0.7"/>
    <position name="act_thumb_joint1" joint="thumb_joint1" kp="3" kv="0.0387" ctrllimited="true" ctrlrange="-0.105 1.163" forcelimited="true" forcerange="-0.7 0.7"/>
    <position name="act_thumb_joint2" joint="thumb_joint2" kp="2" kv="0.0628" ctrllimited="true" ctrlrange="-0.189 1.644" forcelimited="true" forcerange="-0.7 0.7"/>
    <position name="act_thumb_joint3" joint="thumb_joint3" kp="1.5" kv="0.0305" ctrllimited="true" ctrlrange="-0.162 1.719" forcelimited="true" forcerange="-0.7 0.7"/>
  </actuator>
  <custom>
    <numeric name="warpcatch_palm_axes" size="6" data="0 0 1 1 0 0"/>
  </custom>
  <keyframe>
    <key name="start" qpos="-0.687 1.133 1.5617 1.3044 1.3256 1.6452 -1.2254 0 0.15 0.15 0.15 0 0.15 0.15 0.15 0 0.15 0.15 0.15 1 0.3 0.15 0.15" ctrl="-0.687 1.133 1.5617 1.3044 1.3256 1.6452 -1.2254 0 0.15 0.15 0.15 0 0.15 0.15 0.15 0 0.15 0.15 0.15 1 0.3 0.15 0.15"/>
  </keyframe>
</mujoco>
