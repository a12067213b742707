//! `foam.geometry/1`: one frame of render geometry as Parquet (written in its own change).
