# The ISOBUS guidance bridge (tractor_driver guidance_bridge_node) as the SIL's ROS graph runs it
# (scripts/launch_sil.sh --command-interface isobus, sil.launch.py command_interface:=isobus):
# ISO 11783-7 Guidance System Commands (curvature, PGN 44288) to the dynamics node's simulated
# steering ECU, its Guidance Machine Info (PGN 44032) back as /tractor/joint_states.
# The bus between the two processes is python-can's udp_multicast on an interface-local IPv6
# group (ff01::/16: delivered to this machine's sockets only, never put on a network); the
# launchers give each graph its own can_port (6300 + ROS_DOMAIN_ID). The dynamics node's side is
# its can_interface / can_channel / can_port (config/tractor.yaml), the same bus.
# On a tractor (docs/real_tractor.md): can_interface: socketcan, can_channel: can0,
# address_claim: true, and use_sim_time: false.
guidance_bridge_node:
  ros__parameters:
    use_sim_time: true
    can_interface: "udp_multicast"   # one of socketcan, virtual, udp_multicast
    can_channel: "ff01::4953:4f42:5553"  # the udp_multicast group (socketcan: the device, e.g. can0)
    can_port: 43113                  # [UDP port, 1024-65535] udp_multicast only; the launchers set a graph's own
    address_claim: false             # SAE J1939-81 address claim with can-j1939 first (needs can-j1939 for the ROS Python); the simulated ECU does not ask for it
    bridge_address: 128              # [0-253] the bridge's source address (0x80)
    ecu_address: 19                  # [0-253] the steering ECU (SAE J1939: 19, steering controller)
    command_timeout: 0.5             # [s, (0, 60]] controller commands older than this: "not intended to steer"
