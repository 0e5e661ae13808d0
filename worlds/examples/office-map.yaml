# ROS map_server map (made by scripts/make_example_map.py): 8 m x 6 m office floor
image: office-map.pgm
resolution: 0.05
origin: [0.0, 0.0, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
