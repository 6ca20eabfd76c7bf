// The quarter borehole core of configs/hydraulic_fracture.toml: a 100 mm square block
// around a borehole of radius 5 mm at the origin (x = 0 and y = 0 are symmetry planes).
// The bore itself is meshed as region `bore` (the fluid in the well: its storage is the
// wellbore storage); region `rock` is the rest. Triangles of 1 mm along the bore wall and
// along y = 0, where the fracture runs, growing to 5 mm away from it. Regenerate with
//   gmsh hydraulic_fracture.geo -2 -format msh41 -o hydraulic_fracture.msh
a = 5e-3;    // bore radius
L = 0.1;     // block size
hf = 1.0e-3; // cell size on the fracture line and the bore wall
hc = 5.0e-3; // cell size far from them
Point(1) = {0, 0, 0, hf};
Point(2) = {a, 0, 0, hf};
Point(3) = {L, 0, 0, hf};
Point(4) = {L, L, 0, hc};
Point(5) = {0, L, 0, hc};
Point(6) = {0, a, 0, hf};
Line(1) = {2, 3};          // fracture line (rock)
Line(2) = {3, 4};          // right
Line(3) = {4, 5};          // top
Line(4) = {5, 6};          // left (rock)
Circle(5) = {6, 1, 2};     // bore wall
Line(6) = {1, 2};          // bottom of the bore
Line(7) = {6, 1};          // left of the bore
Curve Loop(1) = {1, 2, 3, 4, 5};
Plane Surface(1) = {1};
Curve Loop(2) = {6, -5, 7};
Plane Surface(2) = {2};
Field[1] = Distance;
Field[1].CurvesList = {1, 5};
Field[1].NumPointsPerCurve = 200;
Field[2] = Threshold;
Field[2].InField = 1;
Field[2].SizeMin = hf;
Field[2].SizeMax = hc;
Field[2].DistMin = 3e-3;
Field[2].DistMax = 0.04;
Background Field = 2;
Mesh.MeshSizeExtendFromBoundary = 0;
Mesh.Algorithm = 6;
Physical Surface("rock") = {1};
Physical Surface("bore") = {2};
Physical Curve("bottom") = {1, 6};
Physical Curve("right") = {2};
Physical Curve("top") = {3};
Physical Curve("left") = {4, 7};
Physical Curve("wall") = {5};
