// The sealed cookoff charge of configs/cookoff_seal.toml: half of a 24 mm wide
// aluminium cup (x = 0 is the symmetry axis) holding a 20 mm wide, 16 mm high
// energetic charge, closed by a 2 mm seal. Structured quads of h = 1 mm.
// Regenerate with
//   gmsh cookoff_seal.geo -2 -format msh41 -o cookoff_seal.msh
h = 1.0e-3;
xc = 10e-3;  // charge half-width (the wall's inner face)
xw = 12e-3;  // outer face of the wall
yb = 2e-3;   // top of the base
yc = 18e-3;  // top of the charge (the seal's lower face)
yt = 20e-3;  // top of the seal and of the wall
Point(1) = {0, 0, 0};   Point(2) = {xc, 0, 0};   Point(3) = {xw, 0, 0};
Point(4) = {0, yb, 0};  Point(5) = {xc, yb, 0};  Point(6) = {xw, yb, 0};
Point(7) = {0, yc, 0};  Point(8) = {xc, yc, 0};  Point(9) = {xw, yc, 0};
Point(10) = {0, yt, 0}; Point(11) = {xc, yt, 0}; Point(12) = {xw, yt, 0};
// horizontal lines
Line(1) = {1, 2};   Line(2) = {2, 3};
Line(3) = {4, 5};   Line(4) = {5, 6};
Line(5) = {7, 8};   Line(6) = {8, 9};
Line(7) = {10, 11}; Line(8) = {11, 12};
// vertical lines
Line(9) = {1, 4};   Line(10) = {2, 5};  Line(11) = {3, 6};
Line(12) = {4, 7};  Line(13) = {5, 8};  Line(14) = {6, 9};
Line(15) = {7, 10}; Line(16) = {8, 11}; Line(17) = {9, 12};
Curve Loop(1) = {1, 10, -3, -9};   Plane Surface(1) = {1};  // base under the charge
Curve Loop(2) = {2, 11, -4, -10};  Plane Surface(2) = {2};  // base corner
Curve Loop(3) = {3, 13, -5, -12};  Plane Surface(3) = {3};  // charge
Curve Loop(4) = {4, 14, -6, -13};  Plane Surface(4) = {4};  // wall
Curve Loop(5) = {5, 16, -7, -15};  Plane Surface(5) = {5};  // seal
Curve Loop(6) = {6, 17, -8, -16};  Plane Surface(6) = {6};  // wall beside the seal
Transfinite Curve{1, 3, 5, 7} = xc / h + 1;
Transfinite Curve{2, 4, 6, 8} = (xw - xc) / h + 1;
Transfinite Curve{9, 10, 11} = yb / h + 1;
Transfinite Curve{12, 13, 14} = (yc - yb) / h + 1;
Transfinite Curve{15, 16, 17} = (yt - yc) / h + 1;
Transfinite Surface{1:6};
Recombine Surface{1:6};
Physical Surface("charge") = {3};
Physical Surface("case") = {1, 2, 4, 6};
Physical Surface("seal") = {5};
Physical Curve("heated") = {1, 2, 11, 14, 17};
Physical Curve("vent") = {7};
Physical Curve("axis") = {9, 12, 15};
