"""The real robot: wire protocol, motion-capture datagrams, links, runtime and the virtual robot."""
