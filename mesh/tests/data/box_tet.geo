// Unit square column of two layers (z in [0, 0.5] "lower", [0.5, 1] "upper"), tetrahedra.
//   gmsh box_tet.geo -3 -format msh41 -o box_tet.msh
//   gmsh box_tet.geo -3 -format msh41 -bin -o box_tet_bin.msh
SetFactory("OpenCASCADE");
Box(1) = {0, 0, 0, 1, 1, 0.5};
Box(2) = {0, 0, 0.5, 1, 1, 0.5};
Coherence;
Mesh.MeshSizeMin = 0.45;
Mesh.MeshSizeMax = 0.5;
e = 1e-6;
Physical Volume("lower") = {1};
Physical Volume("upper") = {2};
Physical Surface("bottom") = Surface In BoundingBox{-e, -e, -e, 1 + e, 1 + e, e};
Physical Surface("top") = Surface In BoundingBox{-e, -e, 1 - e, 1 + e, 1 + e, 1 + e};
Physical Surface("left") = Surface In BoundingBox{-e, -e, -e, e, 1 + e, 1 + e};
