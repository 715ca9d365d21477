# Winkler's L-panel (Winkler, Hofstetter & Lehar 2004; the benchmark): the square
# [0, 500]² mm with the lower-right quadrant [250, 500] × [0, 250] removed, meshed with Gmsh
# (`pip install gmsh`, tested with 4.15.2) and written as Gmsh 2.2 ASCII.
#
#   python3 lpanel.py lpanel.msh [H_BAND] [H_FAR]      (defaults 10 and 25 mm)
#
# Physical groups: surfaces `Concrete` and `CZ` (the band x ∈ [0, 250], y ∈ [220, 340] that the
# crack from the re-entrant corner (250, 250) crosses, meshed at H_BAND), curve `Fixed` (the
# bottom edge y = 0, x ∈ [0, 250]) and point `Load` (470, 250), on the arm's underside.
import sys
import gmsh

out = sys.argv[1]
h_band = float(sys.argv[2]) if len(sys.argv) > 2 else 10.0
h_far = float(sys.argv[3]) if len(sys.argv) > 3 else 25.0
gmsh.initialize()
gmsh.option.setNumber("General.Terminal", 0)
gmsh.model.add("lpanel")
occ = gmsh.model.occ
below = occ.addRectangle(0, 0, 0, 250, 220)
band = occ.addRectangle(0, 220, 0, 250, 120)
above = occ.addRectangle(0, 340, 0, 250, 160)
arm = occ.addRectangle(250, 250, 0, 250, 250)
load = occ.addPoint(470, 250, 0)
# Fragments share their common curves: one conforming mesh; the point splits the arm's edge.
occ.fragment([(2, below)], [(2, band), (2, above), (2, arm), (0, load)])
occ.synchronize()
surfaces = [t for _, t in gmsh.model.getEntities(2)]
in_band = [t for t in surfaces if occ.getCenterOfMass(2, t)[0] < 250 and 220 < occ.getCenterOfMass(2, t)[1] < 340]
gmsh.model.addPhysicalGroup(2, [t for t in surfaces if t not in in_band], name="Concrete")
gmsh.model.addPhysicalGroup(2, in_band, name="CZ")
fixed = [t for _, t in gmsh.model.getEntitiesInBoundingBox(-1, -1, -1, 251, 1, 1, 1)]
gmsh.model.addPhysicalGroup(1, fixed, name="Fixed")
point = [t for _, t in gmsh.model.getEntitiesInBoundingBox(469, 249, -1, 471, 251, 1, 0)]
gmsh.model.addPhysicalGroup(0, point, name="Load")
# Element size: H_BAND in (and 60 mm around) the band, H_FAR elsewhere.
f = gmsh.model.mesh.field
box = f.add("Box")
for key, value in [("VIn", h_band), ("VOut", h_far), ("XMin", -1), ("XMax", 260), ("YMin", 215), ("YMax", 345), ("Thickness", 60)]:
    f.setNumber(box, key, value)
f.setAsBackgroundMesh(box)
for key in ["Mesh.MeshSizeExtendFromBoundary", "Mesh.MeshSizeFromPoints", "Mesh.MeshSizeFromCurvature"]:
    gmsh.option.setNumber(key, 0)
gmsh.model.mesh.generate(2)
gmsh.option.setNumber("Mesh.MshFileVersion", 2.2)
gmsh.write(out)
gmsh.finalize()
