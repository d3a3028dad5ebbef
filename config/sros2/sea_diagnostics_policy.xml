<?xml version="1.0" encoding="UTF-8"?>
<!--
  SROS 2 access-control policy for sea_diagnostics (docs/security.md), the input of
    ros2 security create_permission <keystore> /sea_diagnostics/<enclave> sea_diagnostics_policy.xml
  Three enclaves:
    monitor           the sea_monitor node: reads the joints' topics, publishes its diagnostics and
                      fault flag, answers its own parameter services and ~/reset_faults;
    safety_controller the one node allowed to set the monitor's parameters and reset its faults
                      (rename the node to yours); it reads the fault flag and the diagnostics;
    driver            the joint driver that publishes the five input topics.
  Any other participant on the domain, signed by the same CA but not granted here, can neither set
  the monitor's parameters nor call ~/reset_faults nor publish readings it would take for the
  robot's. Topics are relative to the namespace ns, as the nodes resolve them.
-->
<policy version="0.2.0">
  <enclaves>
    <enclave path="/sea_diagnostics/monitor">
      <profiles>
        <profile ns="/" node="sea_monitor">
          <topics subscribe="ALLOW">
            <topic>joint_states</topic>
            <topic>motor_states</topic>
            <topic>sea_torque</topic>
            <topic>motor_current</topic>
            <topic>motor_voltage</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>/diagnostics</topic>
            <topic>sensor_fault</topic>
            <topic>~/residuals</topic>
            <topic>~/suspects</topic>
            <topic>rosout</topic>
            <topic>parameter_events</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/reset_faults</service>
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/get_type_description</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/sea_diagnostics/safety_controller">
      <profiles>
        <profile ns="/" node="safety_controller">
          <topics subscribe="ALLOW">
            <topic>sensor_fault</topic>
            <topic>/sea_monitor/suspects</topic>
            <topic>/diagnostics</topic>
            <topic>parameter_events</topic>
          </topics>
          <topics publish="ALLOW">
            <topic>rosout</topic>
          </topics>
          <services request="ALLOW">
            <service>/sea_monitor/reset_faults</service>
            <service>/sea_monitor/describe_parameters</service>
            <service>/sea_monitor/get_parameters</service>
            <service>/sea_monitor/list_parameters</service>
            <service>/sea_monitor/set_parameters</service>
            <service>/sea_monitor/set_parameters_atomically</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <enclave path="/sea_diagnostics/driver">
      <profiles>
        <profile ns="/" node="joint_driver">
          <topics publish="ALLOW">
            <topic>joint_states</topic>
            <topic>motor_states</topic>
            <topic>sea_torque</topic>
            <topic>motor_current</topic>
            <topic>motor_voltage</topic>
            <topic>rosout</topic>
          </topics>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
