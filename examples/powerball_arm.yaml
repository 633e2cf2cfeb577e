# Six joints from three modules of two joints each (catalog: powerball.yaml).
name: powerball_arm
catalog: powerball.yaml
sequence: [powerball, tube_300, powerball, tube_300, powerball]
