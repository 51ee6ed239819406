"""The paper's numbers (Tables 1 and 2, real TIAGo) and the labels its tables use."""

from __future__ import annotations

METHOD_LABELS: dict[str, str] = {
    "oracle": "OptiTrack (oracle)", "placenet-tactile": "Tactile PlaceNet",
    "placenet-tactile-ft": "Tactile + F/T PlaceNet", "placenet-ft": "F/T PlaceNet",
    "pca": "PCA (Tactile)", "hough": "Hough (Tactile)",
    "structure-tensor": "Structure tensor (Tactile)",
}
OBJECT_LABELS: dict[str, str] = {
    "cylinder": "Cylinder", "cuboid": "Cuboid", "pringles": "Pringles",
    "glue_bottle": "Glue Bottle", "tabasco": "Tabasco", "mallow_pop": "Mallow Pop",
    "cheez_it": "Cheez It", "shampoo": "Shampoo", "lipstick": "Lipstick",
}

# The paper's numbers (real TIAGo), cell = (success, angular error) as printed; None = blank.
PaperCell = tuple[str, str | None]
PAPER: dict[int, dict[str, dict[str, PaperCell]]] = {
    1: {
        "oracle": {"cylinder": ("90%", None), "cuboid": ("95%", None),
                   "average": ("92.5%", None)},
        "placenet-tactile": {"cylinder": ("95%", "0.06 ± 0.03"),
                             "cuboid": ("85%", "0.17 ± 0.12"),
                             "average": ("90.0%", "0.11 ± 0.08")},
        "placenet-tactile-ft": {"cylinder": ("90%", "0.08 ± 0.04"),
                                "cuboid": ("85%", "0.16 ± 0.19"),
                                "average": ("87.5%", "0.12 ± 0.08")},
        "placenet-ft": {"cylinder": ("15%", "0.38 ± 0.26"), "cuboid": ("25%", "0.39 ± 0.32"),
                        "average": ("20.0%", "0.38 ± 0.29")},
        "pca": {"cylinder": ("90%", "0.07 ± 0.02"), "cuboid": ("10%", "0.83 ± 0.42"),
                "average": ("50%", "0.45 ± 0.22")},
        "hough": {"cylinder": ("80%", "0.09 ± 0.04"), "cuboid": ("10%", "0.76 ± 0.37"),
                  "average": ("45%", "0.42 ± 0.21")},
    },
    2: {
        "placenet-tactile": {
            "pringles": ("90%", "0.07 ± 0.03"), "glue_bottle": ("85%", "0.08 ± 0.04"),
            "tabasco": ("85%", "0.10 ± 0.13"), "mallow_pop": ("80%", "0.16 ± 0.10"),
            "cheez_it": ("80%", "0.10 ± 0.06"), "shampoo": ("85%", "0.06 ± 0.03"),
            "lipstick": ("90%", None), "average": ("85%", "0.09 ± 0.07")},
        "placenet-tactile-ft": {
            "pringles": ("85%", "0.13 ± 0.20"), "glue_bottle": ("80%", "0.09 ± 0.04"),
            "tabasco": ("70%", "0.16 ± 0.10"), "mallow_pop": ("70%", "0.14 ± 0.10"),
            "cheez_it": ("85%", "0.05 ± 0.06"), "shampoo": ("75%", "0.10 ± 0.06"),
            "lipstick": ("80%", None), "average": ("77%", "0.12 ± 0.10")},
        "pca": {
            "pringles": ("90%", "0.08 ± 0.06"), "glue_bottle": ("90%", "0.07 ± 0.03"),
            "tabasco": ("15%", "0.79 ± 0.61"), "mallow_pop": ("20%", "0.70 ± 0.45"),
            "cheez_it": ("80%", "0.09 ± 0.05"), "shampoo": ("75%", "0.08 ± 0.0"),
            "lipstick": ("85%", None), "average": ("65%", "0.30 ± 0.24")},
        "hough": {
            "pringles": ("85%", "0.11 ± 0.06"), "glue_bottle": ("80%", "0.10 ± 0.03"),
            "tabasco": ("60%", "0.20 ± 0.30"), "mallow_pop": ("50%", "0.35 ± 0.37"),
            "cheez_it": ("70%", "0.12 ± 0.08"), "shampoo": ("70%", "0.16 ± 0.32"),
            "lipstick": ("80%", None), "average": ("70%", "0.17 ± 0.17")},
    },
}

