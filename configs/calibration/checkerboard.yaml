# A printed checkerboard: 10 x 7 squares of 25 mm (9 x 6 inner corners). OpenCV finds it
# only whole; its orientation is ambiguous, so it serves the intrinsics, not the pose.
board:
  kind: checkerboard
  columns: 10          # squares
  rows: 7
  square: 0.025        # m
