name: no_joints
catalog: ../../../modules_db/rmms.yaml
sequence: [link_100, link_200]
