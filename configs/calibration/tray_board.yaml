# A ChArUco board to lay on the tray for the camera's pose (`coretray calibrate
# --tray-board IMAGE --board configs/calibration/tray_board.yaml --board-pose X Y Z YAW`):
# 8 x 6 squares of 40 mm (32 x 24 cm), its markers large enough for its markers to be read from 0.6 m away.
board:
  kind: charuco
  columns: 8           # squares
  rows: 6
  square: 0.040        # m
  marker: 0.031        # m
  dictionary: DICT_4X4_50
