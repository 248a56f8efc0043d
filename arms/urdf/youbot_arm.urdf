<?xml version="1.0"?>
<!-- The KUKA youBot arm, written for limen from the published joint origins, axes and
     limits of youbot_description (urdf/youbot_arm/arm.urdf.xacro) as youbot.md tabulates
     them: origins in metres and radians, velocity pi/2 rad/s as the published URDF gives
     every arm joint. Limits are the ranges of the paper limen implements (Huang et al.:
     theta1 +-170, theta2 -65/+90, theta3 +-150, theta4 +-102.5 degrees, its rounding of
     the manufacturer's) in the driver convention (zero at each mechanical stop), written
     in full precision; youbot_description's own are 0..5.89921, 0..2.70526,
     -5.18363..0, 0..3.57792 and 0..5.84685.
     No meshes or inertias: kinematics only. -->
<robot name="youbot_arm">
  <link name="arm_link_0"/><link name="arm_link_1"/><link name="arm_link_2"/>
  <link name="arm_link_3"/><link name="arm_link_4"/><link name="arm_link_5"/>
  <joint name="arm_joint_1" type="revolute">
    <parent link="arm_link_0"/><child link="arm_link_1"/>
    <origin xyz="0.024 0 0.096" rpy="0 0 2.96705972839036036"/><axis xyz="0 0 -1"/>
    <limit lower="0" upper="5.9341194567807207" effort="9.5" velocity="1.5707963267948966"/>
  </joint>
  <joint name="arm_joint_2" type="revolute">
    <parent link="arm_link_1"/><child link="arm_link_2"/>
    <origin xyz="0.033 0 0.019" rpy="0 -1.13446401379631423 0"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="2.7052603405912108" effort="9.5" velocity="1.5707963267948966"/>
  </joint>
  <joint name="arm_joint_3" type="revolute">
    <parent link="arm_link_2"/><child link="arm_link_3"/>
    <origin xyz="0 0 0.155" rpy="0 2.54818070791172113 0"/><axis xyz="0 1 0"/>
    <limit lower="-5.1661745859032155" upper="0.069813170079773182" effort="6" velocity="1.5707963267948966"/>
  </joint>
  <joint name="arm_joint_4" type="revolute">
    <parent link="arm_link_3"/><child link="arm_link_4"/>
    <origin xyz="0 0 0.135" rpy="0 -1.78896248329418772 0"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="3.5779249665883754" effort="2" velocity="1.5707963267948966"/>
  </joint>
  <joint name="arm_joint_5" type="revolute">
    <parent link="arm_link_4"/><child link="arm_link_5"/>
    <origin xyz="-0.002 0 0.130" rpy="0 0 2.92342649709050217"/><axis xyz="0 0 -1"/>
    <limit lower="0" upper="5.84685" effort="1" velocity="1.5707963267948966"/>
  </joint>
</robot>
