<!-- The occwm node in namespace /occwm: frames in on /occwm/frames, the camera pose from tf
     (world -> camera, an optical frame), forecasts out on /occwm/forecast, /occwm/forecast_cloud
     and /occwm/forecast_markers, the service /occwm/forecast. docs/on-a-robot.md.
       ROS_PACKAGE_PATH=$PWD/build/ros:$ROS_PACKAGE_PATH roslaunch ros/launch/occwm.launch \
         model:=$PWD/models/roboocc-aligned-small.occwm -->
<launch>
  <arg name="model" />
  <arg name="threads" default="1" />
  <arg name="precision" default="auto" />
  <arg name="rollout" default="1" />
  <arg name="snapshot" default="" />
  <arg name="snapshot_every" default="0" />
  <arg name="world_frame" default="world" />
  <arg name="camera_frame" default="camera" />
  <arg name="use_tf" default="true" />
  <group ns="occwm">
    <node name="occwm" pkg="occwm_ros" type="occwm_ros" output="screen"
          required="true">
      <param name="model" value="$(arg model)" />
      <param name="threads" value="$(arg threads)" />
      <param name="precision" value="$(arg precision)" />
      <param name="rollout" value="$(arg rollout)" />
      <param name="snapshot" value="$(arg snapshot)" />
      <param name="snapshot_every" value="$(arg snapshot_every)" />
      <param name="world_frame" value="$(arg world_frame)" />
      <param name="camera_frame" value="$(arg camera_frame)" />
      <param name="use_tf" value="$(arg use_tf)" />
    </node>
  </group>
</launch>
