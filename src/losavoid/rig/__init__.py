"""The rig: what stands in for the hardware on one machine, apart from what runs beside a real
robot. ``virtual`` (the firmware under MicroPython with a simulated motor plant and serial
port), ``sil`` (the software-in-the-loop run: runtime, link and virtual robot together, and
the replay check of its log), ``faults`` (link and pose faults injected between them) and
``sim_ros2`` (the simulator as a ROS 2 robot)."""
