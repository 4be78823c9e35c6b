# A short track for CI and quick checks: 8 slabs of 6.5 m (52 m), slabs 1-5 and 8 known and
# healthy, slabs 6-7 estimated (20 CA mortar units). Every other entry is config/model.yaml's.
geometry:
  slabs: {value: 8, unit: "-", source: "short CI track (paper: 16)"}
  known_slabs_before: {value: 5, unit: "-", source: "as in the paper (slabs 1-5 known)"}
  known_slabs_after: {value: 1, unit: "-", source: "as in the paper (last slab known)"}
