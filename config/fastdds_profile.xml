<?xml version="1.0" encoding="UTF-8" ?>
<!-- Fast DDS participant profile of the uav_ls_rl demo, tests and benchmark (the default
     profile while FASTRTPS_DEFAULT_PROFILES_FILE points here). A participant announces
     itself 5 times at start, then every 3 s; on a loaded machine a newcomer is regularly
     missed by all 5, so nodes met only 3 s late. 20 announcements 100 ms apart make
     discovery prompt. -->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="uav_ls_rl_prompt_discovery" is_default_profile="true">
    <rtps><builtin><discovery_config>
      <initialAnnouncements>
        <count>20</count><period><sec>0</sec><nanosec>100000000</nanosec></period>
      </initialAnnouncements>
    </discovery_config></builtin></rtps>
  </participant>
</profiles>
