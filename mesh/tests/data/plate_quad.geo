// 2 x 1 plate, quadrilaterals (recombined). Regenerate the fixtures with
//   gmsh plate_quad.geo -2 -format msh41 -o plate_quad.msh
//   gmsh plate_quad.geo -2 -format msh41 -bin -o plate_quad_bin.msh
h = 0.4;
Point(1) = {0, 0, 0, h};
Point(2) = {2, 0, 0, h};
Point(3) = {2, 1, 0, h};
Point(4) = {0, 1, 0, h};
Line(1) = {1, 2};
Line(2) = {2, 3};
Line(3) = {3, 4};
Line(4) = {4, 1};
Curve Loop(1) = {1, 2, 3, 4};
Plane Surface(1) = {1};
Physical Surface("rock") = {1};
Physical Curve("bottom") = {1};
Physical Curve("right") = {2};
Physical Curve("top") = {3};
// No name: imported as "boundary_7".
Physical Curve(7) = {4};
Recombine Surface{1};
