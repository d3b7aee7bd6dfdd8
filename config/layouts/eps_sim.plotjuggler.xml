<?xml version='1.0' encoding='UTF-8'?>
<root>
 <tabbed_widget name="Main Window" parent="main_window">
  <Tab tab_name="eps_sim" containers="1">
   <Container>
    <DockSplitter orientation="-" count="4" sizes="0.250000;0.250000;0.250000;0.250000">
     <DockArea name="steering feel">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
        <curve name="/steering/joint_states/handwheel/position" color="#1f77b4"/>
        <curve name="/steering/joint_states/column/effort" color="#d62728"/>
        <curve name="/steering/joint_states/handwheel/effort" color="#2ca02c"/>
      </plot>
     </DockArea>
     <DockArea name="torsion-bar torque over lateral acceleration">
      <plot mode="XYPlot" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
        <curve name="/steering/joint_states/column/effort over /vehicle/imu/linear_acceleration/y" curve_x="/vehicle/imu/linear_acceleration/y" curve_y="/steering/joint_states/column/effort" color="#1f77b4"/>
      </plot>
     </DockArea>
     <DockArea name="vehicle response">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
        <curve name="/vehicle/odom/twist/twist/angular/z" color="#1f77b4"/>
        <curve name="/vehicle/imu/linear_acceleration/y" color="#d62728"/>
        <curve name="/vehicle/slip/sideslip_angle/position" color="#2ca02c"/>
        <curve name="/vehicle/odom/twist/twist/angular/x" color="#ff7f0e"/>
        <curve name="/steering/joint_states/road_wheel/position" color="#9467bd"/>
      </plot>
     </DockArea>
     <DockArea name="motor">
      <plot mode="TimeSeries" style="Lines" flip_x="false" flip_y="false">
       <range left="0" right="1" top="1" bottom="0"/>
       <limitY/>
        <curve name="/eps/motor_command/assist_motor/effort" color="#1f77b4"/>
        <curve name="/steering/motor/motor_current/effort" color="#d62728"/>
        <curve name="/steering/motor/motor_voltage/effort" color="#2ca02c"/>
        <curve name="/steering/motor/assist_torque_column/effort" color="#ff7f0e"/>
        <curve name="/eps/assist_torque/assist_total/effort" color="#9467bd"/>
      </plot>
     </DockArea>
    </DockSplitter>
   </Container>
  </Tab>
  <currentTabIndex index="0"/>
 </tabbed_widget>
 <use_relative_time_offset enabled="0"/>
 <previouslyLoaded_Datafiles/>
</root>
