<?xml version="1.0" encoding="UTF-8"?>
<!--
  DDS-Security permissions of the sea_monitor participant (OMG DDS-Security 1.1, section 9.4.1.3),
  for tools other than SROS 2; with SROS 2, ros2 security create_permission writes the equivalent
  from sea_diagnostics_policy.xml. Before signing it with the permissions CA, make subject_name
  the subject of the monitor's identity certificate (SROS 2 writes CN=<enclave>), and set the
  validity and the domain. ROS 2 names map to DDS topics as rt/<topic>, rq/<service>Request and
  rr/<service>Reply. Everything not allowed is denied: the monitor takes readings only from the
  five input topics and answers requests only on its own services.
-->
<dds>
  <permissions>
    <grant name="/sea_diagnostics/monitor">
      <subject_name>CN=/sea_diagnostics/monitor</subject_name>
      <validity>
        <not_before>2026-01-01T00:00:00</not_before>
        <not_after>2036-01-01T00:00:00</not_after>
      </validity>
      <allow_rule>
        <domains>
          <id>0</id>
        </domains>
        <publish>
          <topics>
            <topic>rt/diagnostics</topic>
            <topic>rt/sensor_fault</topic>
            <topic>rt/sea_monitor/residuals</topic>
            <topic>rt/sea_monitor/suspects</topic>
            <topic>rt/rosout</topic>
            <topic>rt/parameter_events</topic>
            <topic>rr/sea_monitor/reset_faultsReply</topic>
            <topic>rr/sea_monitor/describe_parametersReply</topic>
            <topic>rr/sea_monitor/get_parameter_typesReply</topic>
            <topic>rr/sea_monitor/get_parametersReply</topic>
            <topic>rr/sea_monitor/get_type_descriptionReply</topic>
            <topic>rr/sea_monitor/list_parametersReply</topic>
            <topic>rr/sea_monitor/set_parametersReply</topic>
            <topic>rr/sea_monitor/set_parameters_atomicallyReply</topic>
          </topics>
        </publish>
        <subscribe>
          <topics>
            <topic>rt/joint_states</topic>
            <topic>rt/motor_states</topic>
            <topic>rt/sea_torque</topic>
            <topic>rt/motor_current</topic>
            <topic>rt/motor_voltage</topic>
            <topic>rq/sea_monitor/reset_faultsRequest</topic>
            <topic>rq/sea_monitor/describe_parametersRequest</topic>
            <topic>rq/sea_monitor/get_parameter_typesRequest</topic>
            <topic>rq/sea_monitor/get_parametersRequest</topic>
            <topic>rq/sea_monitor/get_type_descriptionRequest</topic>
            <topic>rq/sea_monitor/list_parametersRequest</topic>
            <topic>rq/sea_monitor/set_parametersRequest</topic>
            <topic>rq/sea_monitor/set_parameters_atomicallyRequest</topic>
          </topics>
        </subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
