# rmms search with the torque check (task.torque): which X5 actuators hold 1 kg at these points?
# Two actuators on an X5 link of 0.3 or 0.5 m, the axes horizontal (base Rot(x, 90)), the tool
# 0.2 m past the second actuator. The targets are points of X5-9, link 0.5 m, X5-9, 0.32 to 0.48 m
# from the first axis and at least 0.3 m out from it horizontally: every arm with a link reaches
# them on paper, but 1 kg there needs about 3 N*m at the first joint, more than an X5-1's 2.5 N*m.
#   rmms search configs/search_hebi_torque.yaml --top 4
name: hebi_torque
catalog: ../modules_db/hebi.yaml
base: "Rot(x, 90)"
tool: "Trans(0.2, 0, 0)"
task:
  targets: search_hebi_torque_targets.csv   # x,y,z,roll,pitch,yaw (m, deg); only x and z are met
  task: xz
  payload: {mass: 1.0, com: [0, 0, 0]}      # kg, its CoM in the tool frame (m)
  torque: true                              # a target counts only where every joint is within its effort
space:
  joints: [2, 2]
  max_modules: 3
  modules: [X5-1, X5-4, X5-9, X5_link]
  first: [X5-1, X5-4, X5-9]
  last: [X5-1, X5-4, X5-9]
  params:
    X5_link.extension: [0.3, 0.5]
objective: [reach, mass]
ik: {restarts: 20}
