<mujoco model="panda_allegro">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false" balanceinertia="true" fusestatic="false"/>
  <default>
    <default class="collision">
      <geom group="3" contype="1" conaffinity="1"/>
    </default>
    <default class="visual">
      <geom group="1" contype="0" conaffinity="0"/>
    </default>
  </default>
  <worldbody>
    <body name="panda_link0">
      <inertial pos="-0.032045376 0 0.063590925" mass="0.629769" diaginertia="0.00207139739382096 0.0034022217 0.00372330280617904" quat="6.68526260785679e-16 0.996421313341119 -8.3771364616121e-17 0.0845255364937715"/>
      <geom name="panda_link0_col0" class="collision" type="cylinder" size="0.09 0.07" pos="0 0 0.07"/>
      <geom name="panda_link0_col1" class="collision" type="box" size="0.06 0.07 0.05" pos="-0.1 0 0.05"/>
      <geom name="panda_link0_vis0" class="visual" type="cylinder" size="0.09 0.07" pos="0 0 0.07" rgba="0.92 0.92 0.92 1"/>
      <geom name="panda_link0_vis1" class="visual" type="box" size="0.06 0.07 0.05" pos="-0.1 0 0.05" rgba="0.92 0.92 0.92 1"/>
      <body name="panda_link1" pos="0 0 0.333">
        <joint name="panda_joint1" type="hinge" axis="0 0 1" limited="true" range="-2.8973 2.8973" armature="0.1"/>
        <inertial pos="0 0 -0.061923077" mass="4.970684" diaginertia="0.0096354798 0.027247094 0.027935342" quat="0.707106781186548 0 -0.707106781186548 0"/>
        <geom name="panda_link1_col0" class="collision" type="cylinder" size="0.06 0.07" pos="0 0 -0.115"/>
        <geom name="panda_link1_col1" class="collision" type="cylinder" size="0.06 0.06" quat="0.707106790659974 0.707106771713121 0 0"/>
        <geom name="panda_link1_vis0" class="visual" type="cylinder" size="0.06 0.07" pos="0 0 -0.115" rgba="0.92 0.92 0.92 1"/>
        <geom name="panda_link1_vis1" class="visual" type="cylinder" size="0.06 0.06" quat="0.707106790659974 0.707106771713121 0 0" rgba="0.92 0.92 0.92 1"/>
        <body name="panda_link2" quat="0.707106790659974 -0.707106771713121 0 0">
          <joint name="panda_joint2" type="hinge" axis="0 0 1" limited="true" range="-1.7628 1.7628" armature="0.1"/>
          <inertial pos="0 -0.0625 0" mass="0.646926" diaginertia="0.001237246 0.0036645662 0.0037373454" quat="0.5 0.5 0.5 0.5"/>
          <geom name="panda_link2_col0" class="collision" type="cylinder" size="0.06 0.06"/>
          <geom name="panda_link2_col1" class="collision" type="cylinder" size="0.06 0.1" pos="0 -0.1 0" quat="0.707106790659974 0.707106771713121 0 0"/>
          <geom name="panda_link2_vis0" class="visual" type="cylinder" size="0.06 0.06" rgba="0.92 0.92 0.92 1"/>
          <geom name="panda_link2_vis1" class="visual" type="cylinder" size="0.06 0.1" pos="0 -0.1 0" quat="0.707106790659974 0.707106771713121 0 0" rgba="0.92 0.92 0.92 1"/>
          <body name="panda_link3" pos="0 -0.316 1.9349419e-17" quat="0.707106790659974 0.707106771713121 0 0">
            <joint name="panda_joint3" type="hinge" axis="0 0 1" limited="true" range="-2.8973 2.8973" armature="0.1"/>
            <inertial pos="0.034541522 0 -0.04650519" mass="3.228604" diaginertia="0.00668646527827776 0.0171127947217222 0.017176712" quat="0.287096419539111 0.287096419539106 0.646200933060168 -0.646200933060156"/>
            <geom name="panda_link3_col0" class="collision" type="cylinder" size="0.06 0.07" pos="0 0 -0.08"/>
            <geom name="panda_link3_col1" class="collision" type="cylinder" size="0.055 0.06" pos="0.0825 0 0" quat="0.707106790659974 0.707106771713121 0 0"/>
            <geom name="panda_link3_vis0" class="visual" type="cylinder" size="0.06 0.07" pos="0 0 -0.08" rgba="0.92 0.92 0.92 1"/>
            <geom name="panda_link3_vis1" class="visual" type="cylinder" size="0.055 0.06" pos="0.0825 0 0" quat="0.707106790659974 0.707106771713121 0 0" rgba="0.92 0.92 0.92 1"/>
            <body name="panda_link4" pos="0.0825 0 0" quat="0.707106790659974 0.707106771713121 0 0">
              <joint name="panda_joint4" type="hinge" axis="0 0 1" limited="true" range="-3.0718 -0.0698" armature="0.1"/>
              <inertial pos="-0.040249392 0.053665856 0" mass="3.587895" diaginertia="0.00643824359531493 0.016952535 0.0172439104046851" quat="0.631895264661567 0.631895264661567 -0.317345827920091 -0.317345827920091"/>
              <geom name="panda_link4_col0" class="collision" type="cylinder" size="0.055 0.06"/>
              <geom name="panda_link4_col1" class="collision" type="box" size="0.055 0.055 0.05" pos="-0.045 0.06 0"/>
              <geom name="panda_link4_col2" class="collision" type="cylinder" size="0.055 0.05" pos="-0.0825 0.11 0" quat="0.707106790659974 0.707106771713121 0 0"/>
              <geom name="panda_link4_vis0" class="visual" type="cylinder" size="0.055 0.06" rgba="0.92 0.92 0.92 1"/>
              <geom name="panda_link4_vis1" class="visual" type="box" size="0.055 0.055 0.05" pos="-0.045 0.06 0" rgba="0.92 0.92 0.92 1"/>
              <geom name="panda_link4_vis2" class="visual" type="cylinder" size="0.055 0.05" pos="-0.0825 0.11 0" quat="0.707106790659974 0.707106771713121 0 0" rgba="0.92 0.92 0.92 1"/>
              <body name="panda_link5" pos="-0.0825 0.384 2.3513219e-17" quat="0.707106790659974 -0.707106771713121 0 0">
                <joint name="panda_joint5" type="hinge" axis="0 0 1" limited="true" range="-2.8973 2.8973" armature="0.05"/>
                <inertial pos="0 0.018099548 -0.12058824" mass="1.225946" diaginertia="0.0029345360593133 0.00899270224068669 0.010218611" quat="0.0653788326860362 -0.704077842455372 -0.0653788326860362 0.704077842455372"/>
                <geom name="panda_link5_col0" class="collision" type="cylinder" size="0.055 0.1" pos="0 0 -0.15"/>
                <geom name="panda_link5_col1" class="collision" type="cylinder" size="0.05 0.05" pos="0 0.08 -0.17"/>
                <geom name="panda_link5_col2" class="collision" type="cylinder" size="0.05 0.05" quat="0.707106790659974 0.707106771713121 0 0"/>
                <geom name="panda_link5_vis0" class="visual" type="cylinder" size="0.055 0.1" pos="0 0 -0.15" rgba="0.92 0.92 0.92 1"/>
                <geom name="panda_link5_vis1" class="visual" type="cylinder" size="0.05 0.05" pos="0 0.08 -0.17" rgba="0.92 0.92 0.92 1"/>
                <geom name="panda_link5_vis2" class="visual" type="cylinder" size="0.05 0.05" quat="0.707106790659974 0.707106771713121 0 0" rgba="0.92 0.92 0.92 1"/>
                <body name="panda_link6" quat="0.707106790659974 0.707106771713121 0 0">
                  <joint name="panda_joint6" type="hinge" axis="0 0 1" limited="true" range="-0.0175 3.7525" armature="0.05"/>
                  <inertial pos="0.022603629 0 -0.01" mass="1.666555" diaginertia="0.002348774 0.0030838284 0.0032740683" quat="0.707106781186548 0.707106781186548 0 0"/>
                  <geom name="panda_link6_col0" class="collision" type="cylinder" size="0.05 0.05" pos="0 0 -0.01"/>
                  <geom name="panda_link6_col1" class="collision" type="box" size="0.04 0.045 0.045" pos="0.05 0 -0.01"/>
                  <geom name="panda_link6_vis0" class="visual" type="cylinder" size="0.05 0.05" pos="0 0 -0.01" rgba="0.92 0.92 0.92 1"/>
                  <geom name="panda_link6_vis1" class="visual" type="box" size="0.04 0.045 0.045" pos="0.05 0 -0.01" rgba="0.92 0.92 0.92 1"/>
                  <body name="panda_link7" pos="0.088 0 0" quat="0.707106790659974 0.707106771713121 0 0">
                    <joint name="panda_joint7" type="hinge" axis="0 0 1" limited="true" range="-2.8973 2.8973" armature="0.05"/>
                    <inertial pos="0 0 0.0445" mass="0.735522" diaginertia="0.00074471602 0.001330069 0.001330069" quat="0.707106781186548 0 -0.707106781186548 0"/>
                    <geom name="panda_link7_col0" class="collision" type="cylinder" size="0.045 0.0625" pos="0 0 0.0445"/>
                    <geom name="panda_link7_vis0" class="visual" type="cylinder" size="0.045 0.0625" pos="0 0 0.0445" rgba="0.92 0.92 0.92 1"/>
                    <body name="panda_hand_mount" pos="0 0 0.107" quat="0.92387953316136 0 0 -0.382683430795673">
                      <inertial pos="0 0 0.006" mass="0.1" diaginertia="5.1825e-05 5.1825e-05 0.00010125"/>
                      <geom name="panda_hand_mount_col0" class="collision" type="cylinder" size="0.045 0.006" pos="0 0 0.006"/>
                      <geom name="panda_hand_mount_vis0" class="visual" type="cylinder" size="0.045 0.006" pos="0 0 0.006" rgba="0.5 0.5 0.5 1"/>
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
    <exclude name="x_panda_link0__panda_link1" body1="panda_link0" body2="panda_link1"/>
    <exclude name="x_panda_link1__panda_link2" body1="panda_link1" body2="panda_link2"/>
    <exclude name="x_panda_link2__panda_link3" body1="panda_link2" body2="panda_link3"/>
    <exclude name="x_panda_link3__panda_link4" body1="panda_link3" body2="panda_link4"/>
    <exclude name="x_panda_link4__panda_link5" body1="panda_link4" body2="panda_link5"/>
    <exclude name="x_panda_link5__panda_link6" body1="panda_link5" body2="panda_link6"/>
    <exclude name="x_panda_link6__panda_link7" body1="panda_link6" body2="panda_link7"/>
    <exclude name="x_panda_link6__panda_hand_mount" body1="panda_link6" body2="panda_hand_mount"/>
    <exclude name="x_panda_link6__allegro_palm" body1="panda_link6" body2="allegro_palm"/>
    <exclude name="x_panda_link7__panda_hand_mount" body1="panda_link7" body2="panda_hand_mount"/>
    <exclude name="x_panda_link7__allegro_palm" body1="panda_link7" body2="allegro_palm"/>
    <exclude name="x_panda_hand_mount__allegro_palm" body1="panda_hand_mount" body2="allegro_palm"/>
    <exclude name="x_panda_link7__index_link0" body1="panda_link7" body2="index_link0"/>
    <exclude name="x_panda_hand_mount__index_link0" body1="panda_hand_mount" body2="index_link0"/>
    <exclude name="x_allegro_palm__index_link0" body1="allegro_palm" body2="index_link0"/>
    <exclude name="x_index_link0__index_link1" body1="index_link0" body2="index_link1"/>
    <exclude name="x_index_link1__index_link2" body1="index_link1" body2="index_link2"/>
    <exclude name="x_index_link2__index_link3" body1="index_link2" body2="index_link3"/>
    <exclude name="x_index_link2__index_tip" body1="index_link2" body2="index_tip"/>
    <exclude name="x_index_link3__index_tip" body1="index_link3" body2="index_tip"/>
    <exclude name="x_panda_link7__middle_link0" body1="panda_link7" body2="middle_link0"/>
    <exclude name="x_panda_hand_mount__middle_link0" body1="panda_hand_mount" body2="middle_link0"/>
    <exclude name="x_allegro_palm__middle_link0" body1="allegro_palm" body2="middle_link0"/>
    <exclude name="x_middle_link0__middle_link1" body1="middle_link0" body2="middle_link1"/>
    <exclude name="x_middle_link1__middle_link2" body1="middle_link1" body2="middle_link2"/>
    <exclude name="x_middle_link2__middle_link3" body1="middle_link2" body2="middle_link3"/>
    <exclude name="x_middle_link2__middle_tip" body1="middle_link2" body2="middle_tip"/>
    <exclude name="x_middle_link3__middle_tip" body1="middle_link3" body2="middle_tip"/>
    <exclude name="x_panda_link7__ring_link0" body1="panda_link7" body2="ring_link0"/>
    <exclude name="x_panda_hand_mount__ring_link0" body1="panda_hand_mount" body2="ring_link0"/>
    <exclude name="x_allegro_palm__ring_link0" body1="allegro_palm" body2="ring_link0"/>
    <exclude name="x_ring_link0__ring_link1" body1="ring_link0" body2="ring_link1"/>
    <exclude name="x_ring_link1__ring_link2" body1="ring_link1" body2="ring_link2"/>
    <exclude name="x_ring_link2__ring_link3" body1="ring_link2" body2="ring_link3"/>
    <exclude name="x_ring_link2__ring_tip" body1="ring_link2" body2="ring_tip"/>
    <exclude name="x_ring_link3__ring_tip" body1="ring_link3" body2="ring_tip"/>
    <exclude name="x_panda_link7__thumb_link0" body1="panda_link7" body2="thumb_link0"/>
    <exclude name="x_panda_hand_mount__thumb_link0" body1="panda_hand_mount" body2="thumb_link0"/>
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
    <exclude name="x_panda_link5__panda_link7" body1="panda_link5" body2="panda_link7"/>
  </contact>
  <actuator>
    <position name="act_panda_joint1" joint="panda_joint1" kp="600" kv="68.9" ctrllimited="true" ctrlrange="-2.8973 2.8973" forcelimited="true" forcerange="-87 87"/>
    <position name="act_panda_joint2" joint="panda_joint2" kp="600" kv="57.1" ctrllimited="true" ctrlrange="-1.7628 1.7628" forcelimited="true" forcerange="-87 87"/>
    <position name="act_panda_joint3" joint="panda_joint3" kp="500" kv="54.2" ctrllimited="true" ctrlrange="-2.8973 2.8973" forcelimited="true" forcerange="-87 87"/>
    <position name="act_panda_joint4" joint="panda_joint4" kp="500" kv="44.8" ctrllimited="true" ctrlrange="-3.0718 -0.0698" forcelimited="true" forcerange="-87 87"/>
    <position name="act_panda_joint5" joint="panda_joint5" kp="200" kv="9.48" ctrllimited="true" ctrlrange="-2.8973 2.8973" forcelimited="true" forcerange="-12 12"/>
    <position name="act_panda_joint6" joint="panda_joint6" kp="150" kv="8.69" ctrllimited="true" ctrlrange="-0.0175 3.7525" forcelimited="true" forcerange="-12 12"/>
    <position name="act_panda_joint7" joint="panda_joint7" kp="80" kv="4.14" ctrllimited="true" ctrlrange="-2.8973 2.8973" forcelimited="true" forcerange="-12 12"/>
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
    <key name="start" qpos="0.5307 -1.2699 -1.2615 -1.9523 1.8672 1.6058 1.5981 0 0.15 0.15 0.15 0 0.15 0.15 0.15 0 0.15 0.15 0.15 1 0.3 0.15 0.15" ctrl="0.5307 -1.2699 -1.2615 -1.9523 1.8672 1.6058 1.5981 0 0.15 0.15 0.15 0 0.15 0.15 0.15 0 0.15 0.15 0.15 1 0.3 0.15 0.15"/>
  </keyframe>
</mujoco>
