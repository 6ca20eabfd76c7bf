// The sealed aluminium can of configs/cookoff_fragments*.toml, whole (3D): a case of
// outer radius 11 mm from z = -3 mm (the base's underside, on the heater plate) to
// z = 19 mm (the lid's top), holding a cylindrical cavity of radius 8 mm from z = 0 to
// 16 mm. The cavity is two regions, so one mesh serves the can with and without an
// ullage: "charge" (z 0-12 mm) and "top" (z 12-16 mm: more charge, or the ullage's gas).
// Tetrahedra of about h = 1.5 mm. Regenerate with
//   gmsh cookoff_can.geo -3 -format msh41 -o cookoff_can.msh
SetFactory("OpenCASCADE");
h = 1.5e-3;
Cylinder(1) = {0, 0, -3e-3, 0, 0, 22e-3, 11e-3};
Cylinder(2) = {0, 0, 0, 0, 0, 12e-3, 8e-3};
Cylinder(3) = {0, 0, 12e-3, 0, 0, 4e-3, 8e-3};
BooleanFragments{ Volume{1}; Delete; }{ Volume{2, 3}; Delete; }
eps = 1e-5;
charge() = Volume In BoundingBox{-8e-3 - eps, -8e-3 - eps, -eps, 8e-3 + eps, 8e-3 + eps, 12e-3 + eps};
top() = Volume In BoundingBox{-8e-3 - eps, -8e-3 - eps, 12e-3 - eps, 8e-3 + eps, 8e-3 + eps, 16e-3 + eps};
all() = Volume{:};
case() = all();
case() -= charge();
case() -= top();
Physical Volume("charge") = {charge()};
Physical Volume("top") = {top()};
Physical Volume("case") = {case()};
bottom() = Surface In BoundingBox{-11e-3 - eps, -11e-3 - eps, -3e-3 - eps, 11e-3 + eps, 11e-3 + eps, -3e-3 + eps};
lid() = Surface In BoundingBox{-11e-3 - eps, -11e-3 - eps, 19e-3 - eps, 11e-3 + eps, 11e-3 + eps, 19e-3 + eps};
outer() = CombinedBoundary{ Volume{all()}; };
outer() -= bottom();
Physical Surface("bottom") = {bottom()};
Physical Surface("outside") = {outer()};
MeshSize{ PointsOf{ Volume{:}; } } = h;
