// The caprock tension plate of configs/caprock_tension_gmsh.toml: 100 mm x 50 mm,
// unstructured triangles of about 2.5 mm. Regenerate with
//   gmsh caprock_plate.geo -2 -format msh41 -o caprock_plate.msh
h = 2.5e-3;
Point(1) = {0, 0, 0, h};
Point(2) = {0.1, 0, 0, h};
Point(3) = {0.1, 0.05, 0, h};
Point(4) = {0, 0.05, 0, h};
Line(1) = {1, 2};
Line(2) = {2, 3};
Line(3) = {3, 4};
Line(4) = {4, 1};
Curve Loop(1) = {1, 2, 3, 4};
Plane Surface(1) = {1};
Physical Surface("caprock") = {1};
Physical Curve("bottom") = {1};
Physical Curve("right") = {2};
Physical Curve("top") = {3};
Physical Curve("left") = {4};
