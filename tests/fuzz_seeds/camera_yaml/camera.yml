%YAML:1.0
---
image_width: 1280
image_height: 720
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1.1564500000000000e+03, 0., 6.6611000000000001e+02, 0.,
       1.1512600000000000e+03, 3.8919999999999999e+02, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -0.24660000000000001, -0.025399999999999999,
       -0.00067000000000000002, 0.000134, 0.010670000000000001 ]
avg_reprojection_error: 4.3e-01
