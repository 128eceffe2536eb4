<!-- vinsm_node on live topics or a played bag (docs/ROS.md):
       roslaunch vinsm_ros vinsm.launch rig:=/path/rig.yaml config:=/path/estimator.yaml
     then play a bag, e.g. the one `vinsm sim` writes with its bag option. -->
<launch>
  <arg name="rig" doc="rig.yaml: calibration and the IMU / image topics"/>
  <arg name="config" default="" doc="estimator.yaml (empty: the defaults)"/>
  <arg name="world_frame" default="world"/>
  <arg name="body_frame" default="imu"/>
  <arg name="reorder_delay" default="0.05" doc="s the IMU must pass a stamp before release"/>
  <arg name="rviz" default="true"/>

  <node pkg="vinsm_ros" type="vinsm_node" name="vinsm_node" output="screen" required="true">
    <param name="rig" value="$(arg rig)"/>
    <param name="config" value="$(arg config)"/>
    <param name="world_frame" value="$(arg world_frame)"/>
    <param name="body_frame" value="$(arg body_frame)"/>
    <param name="reorder_delay" value="$(arg reorder_delay)"/>
  </node>

  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="vinsm_rviz"
        args="-d $(find vinsm_ros)/rviz/vinsm.rviz"/>
</launch>
