# indented with a tab
name: tabs
catalog: ../../../modules_db/rmms.yaml
sequence:
	- roll_base
