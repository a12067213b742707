//! `foam.bubbles/1` in Parquet and MCAP.
