# A hand-written navdata world (format navdata.worldfile/1; reference: docs/maps.md).
# Every length in metres, every angle in radians. A 10 m x 7 m lab: two benches, a
# partition with a gap, a triangular cabinet and two posts.
format: navdata.worldfile/1
name: lab
bounds: [0, 0, 10, 7]
walls:                                  # polylines: consecutive points joined
  - [[0, 0], [10, 0], [10, 7], [0, 7], [0, 0]]
  - [[6, 0], [6, 3]]                    # partition, open above y = 3 m
  - [[6, 4.2], [6, 7]]
boxes:                                  # solid rectangles: centre, [width, height], yaw
  - {center: [2.5, 5.5], size: [3.0, 0.8]}
  - {center: [3.0, 2.0], size: [1.6, 0.7], yaw: 0.4}
polygons:                               # closed polygons, >= 3 points
  - [[8.5, 5.5], [9.6, 5.5], [9.6, 6.6]]
circles:                                # solid discs
  - {center: [8.0, 2.0], radius: 0.15}
  - {center: [8.0, 4.0], radius: 0.15}
