//! The columns of `foam.bubbles/1`, declared once ([`COLUMNS`]) with where a
//! [`BubbleFrame`] keeps each one's values, and the schema ids of the files written with
//! them.

use crate::table::{Column, ColumnType, ColumnType::*, Value, Values};
use foam_core::{BubbleFrame, Vec3};
use std::borrow::Borrow;
use std::ops::Deref;

/// The schema id this build reads (with every older minor version of it, and newer ones
/// with a warning), and the newest it writes: see `schemas/README.md`. 1.1: the optional
/// film columns ([`FILM_COLUMNS`]); 1.2: the optional [`LIQUID_FRACTION`].
///
/// A file is written as the oldest minor version that has everything in it
/// ([`written_schema`]): `foam.bubbles/1` without optional columns, so a run without films
/// gives the very bytes a 1.0 writer gave it, and readers of 1.0 read it without a warning.
pub const SCHEMA: &str = "foam.bubbles/1.2";

/// The optional per-bubble film thickness, nm (float32, from 1.1).
pub const FILM_THICKNESS_NM: &str = "film_thickness_nm";
/// The optional per-bubble lineage (uint64, from 1.1): the two bubbles whose coalescence
/// made this one, both the row's own `id` for a bubble a source made.
pub const PARENT_A: &str = "parent_a";
pub const PARENT_B: &str = "parent_b";
/// The optional per-bubble liquid fraction of the foam around the bubble (float32, from
/// 1.2), held by [`BubbleFrame::liquid_fraction`] ([`Group::Liquid`]).
pub const LIQUID_FRACTION: &str = "liquid_fraction";

/// The film columns, held by [`BubbleFrame::films`] ([`Group::Films`]): written from the
/// frame and read into it, never passed in [`OptionalColumns`](crate::OptionalColumns).
/// They come together: a file has all three or none (a file with some is refused). Give
/// them to [`ParquetFrameWriter::create_with_optional`](super::ParquetFrameWriter::create_with_optional)
/// / [`McapFrameWriter::create_with_optional`](super::McapFrameWriter::create_with_optional)
/// for a file with films ([`film_columns`]).
pub const FILM_COLUMNS: [&str; 3] = [FILM_THICKNESS_NM, PARENT_A, PARENT_B];

/// The optional columns of a file with films (`films`) or without.
pub fn film_columns(films: bool) -> &'static [&'static str] {
    if films {
        &FILM_COLUMNS
    } else {
        &[]
    }
}

/// The optional columns a frame holds in its own fields, as a writer of such frames is
/// created with them: the film columns when the frame has [`BubbleFrame::films`], and
/// [`LIQUID_FRACTION`] when it has [`BubbleFrame::liquid_fraction`].
pub fn frame_columns(f: &BubbleFrame) -> Vec<&'static str> {
    let mut names = film_columns(f.films.is_some()).to_vec();
    if f.liquid_fraction.is_some() {
        names.push(LIQUID_FRACTION);
    }
    names
}

/// The columns, in file order: the one place they are declared, each with where a frame
/// keeps its values. The Parquet schema, the protobuf message (its field numbers are the
/// positions plus one) and its descriptor, the writers (which take each column's values
/// from the frame), the readers (which check the required columns and put each column's
/// values back into a frame) and the test of `schemas/foam.bubbles.md` all follow this
/// list. The columns held once per frame come first: the message's scalar fields 1 and 2.
///
/// A new column goes at the end as `BubbleColumn::optional(name, type, minor, held)` with
/// the minor version of [`SCHEMA`] that adds it: [`Held::Extra`] for one that writers
/// take in and readers return in [`OptionalColumns`](crate::OptionalColumns), a field of
/// the frame otherwise.
pub const COLUMNS: &[BubbleColumn] = &[
    BubbleColumn::required("frame", UInt32, Held::PerFrame(PerFrame::Number)),
    BubbleColumn::required("time_s", Float64, Held::PerFrame(PerFrame::Time)),
    BubbleColumn::required("id", UInt64, Held::PerRow(Field::Id)),
    BubbleColumn::required("x", Float64, Held::PerRow(Field::X)),
    BubbleColumn::required("y", Float64, Held::PerRow(Field::Y)),
    BubbleColumn::required("z", Float64, Held::PerRow(Field::Z)),
    BubbleColumn::required("radius", Float64, Held::PerRow(Field::Radius)),
    BubbleColumn::required("vx", Float64, Held::PerRow(Field::Vx)),
    BubbleColumn::required("vy", Float64, Held::PerRow(Field::Vy)),
    BubbleColumn::required("vz", Float64, Held::PerRow(Field::Vz)),
    BubbleColumn::required("neighbours", UInt32, Held::PerRow(Field::Neighbours)),
    BubbleColumn::required("contacts", UInt32, Held::PerRow(Field::Contacts)),
    BubbleColumn::optional(
        FILM_THICKNESS_NM,
        Float32,
        1,
        Held::PerRow(Field::FilmThickness),
    ),
    BubbleColumn::optional(PARENT_A, UInt64, 1, Held::PerRow(Field::ParentA)),
    BubbleColumn::optional(PARENT_B, UInt64, 1, Held::PerRow(Field::ParentB)),
    BubbleColumn::optional(
        LIQUID_FRACTION,
        Float32,
        2,
        Held::PerRow(Field::LiquidFraction),
    ),
];

/// One column of `foam.bubbles/1`: its declaration (name, type, optional since which
/// minor version; what [`Deref`] gives) and where a frame keeps its values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BubbleColumn {
    pub column: Column,
    pub held: Held,
}

/// Where a [`BubbleFrame`] keeps a column's values.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Held {
    /// Once per frame: the same value on every row of the Parquet table, a scalar field of
    /// the MCAP message; readers take it from the frame index.
    PerFrame(PerFrame),
    /// One value per bubble, in a field of the frame.
    PerRow(Field),
    /// Nowhere in the frame: an optional column whose values travel in
    /// [`OptionalColumns`](crate::OptionalColumns).
    Extra,
}

/// The frame's values held once per frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PerFrame {
    /// [`BubbleFrame::frame`].
    Number,
    /// [`BubbleFrame::time_s`].
    Time,
}

/// The frame's per-bubble fields a column is held in: its own vectors, a component of
/// `pos` (`X`..) or `vel` (`Vx`..), and those of [`BubbleFrame::films`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Field {
    Id,
    X,
    Y,
    Z,
    Radius,
    Vx,
    Vy,
    Vz,
    Neighbours,
    Contacts,
    FilmThickness,
    ParentA,
    ParentB,
    LiquidFraction,
}

/// Optional columns a frame holds together in one field that it has or not: a file has
/// all of them or none, and so does every frame written to it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Group {
    /// [`FILM_COLUMNS`], in [`BubbleFrame::films`].
    Films,
    /// [`LIQUID_FRACTION`], in [`BubbleFrame::liquid_fraction`].
    Liquid,
}

impl BubbleColumn {
    const fn required(name: &'static str, ty: ColumnType, held: Held) -> BubbleColumn {
        BubbleColumn {
            column: Column::required(name, ty),
            held,
        }
    }
    pub(crate) const fn optional(
        name: &'static str,
        ty: ColumnType,
        since_minor: u32,
        held: Held,
    ) -> BubbleColumn {
        BubbleColumn {
            column: Column::optional(name, ty, since_minor),
            held,
        }
    }
    /// Whether the column holds one value per bubble (not once per frame).
    pub fn per_row(&self) -> bool {
        !matches!(self.held, Held::PerFrame(_))
    }
    /// The group of frame-held optional columns the column is one of.
    pub fn group(&self) -> Option<Group> {
        match self.held {
            Held::PerRow(f) => f.group(),
            Held::PerFrame(_) | Held::Extra => None,
        }
    }
}

impl Deref for BubbleColumn {
    type Target = Column;
    fn deref(&self) -> &Column {
        &self.column
    }
}

impl Borrow<Column> for BubbleColumn {
    fn borrow(&self) -> &Column {
        &self.column
    }
}

impl PerFrame {
    /// The value on each of the frame's rows.
    pub(super) fn values(self, f: &BubbleFrame) -> Values {
        match self {
            PerFrame::Number => Values::UInt32(vec![f.frame; f.len()]),
            PerFrame::Time => Values::Float64(vec![f.time_s; f.len()]),
        }
    }
}

impl Field {
    fn group(self) -> Option<Group> {
        match self {
            Field::FilmThickness | Field::ParentA | Field::ParentB => Some(Group::Films),
            Field::LiquidFraction => Some(Group::Liquid),
            _ => None,
        }
    }

    /// The frame's values of the field; `None` for a field of a group the frame does not
    /// have.
    pub(super) fn values(self, f: &BubbleFrame) -> Option<Values> {
        let of = |v: &[Vec3], k: usize| Values::Float64(v.iter().map(|p| p[k]).collect());
        let films = f.films.as_ref();
        Some(match self {
            Field::Id => Values::UInt64(f.id.clone()),
            Field::X => of(&f.pos, 0),
            Field::Y => of(&f.pos, 1),
            Field::Z => of(&f.pos, 2),
            Field::Radius => Values::Float64(f.radius.clone()),
            Field::Vx => of(&f.vel, 0),
            Field::Vy => of(&f.vel, 1),
            Field::Vz => of(&f.vel, 2),
            Field::Neighbours => Values::UInt32(f.neighbours.clone()),
            Field::Contacts => Values::UInt32(f.contacts.clone()),
            Field::FilmThickness => Values::Float32(films?.thickness_nm.clone()),
            Field::ParentA => Values::UInt64(films?.parent_a.clone()),
            Field::ParentB => Values::UInt64(films?.parent_b.clone()),
            Field::LiquidFraction => Values::Float32(f.liquid_fraction.clone()?),
        })
    }

    /// Puts a column's values into the field of a frame being assembled, whose `pos` and
    /// `vel` already have one entry per row (a field of a group makes the group's field).
    /// `None` for values of another type.
    pub(super) fn put(self, f: &mut BubbleFrame, v: Values) -> Option<()> {
        let set = |into: &mut [Vec3], k: usize, v: Vec<f64>| {
            for (p, x) in into.iter_mut().zip(v) {
                p[k] = x;
            }
        };
        match self {
            Field::Id => f.id = Value::unwrap(v)?,
            Field::X => set(&mut f.pos, 0, Value::unwrap(v)?),
            Field::Y => set(&mut f.pos, 1, Value::unwrap(v)?),
            Field::Z => set(&mut f.pos, 2, Value::unwrap(v)?),
            Field::Radius => f.radius = Value::unwrap(v)?,
            Field::Vx => set(&mut f.vel, 0, Value::unwrap(v)?),
            Field::Vy => set(&mut f.vel, 1, Value::unwrap(v)?),
            Field::Vz => set(&mut f.vel, 2, Value::unwrap(v)?),
            Field::Neighbours => f.neighbours = Value::unwrap(v)?,
            Field::Contacts => f.contacts = Value::unwrap(v)?,
            Field::FilmThickness => {
                f.films.get_or_insert_default().thickness_nm = Value::unwrap(v)?
            }
            Field::ParentA => f.films.get_or_insert_default().parent_a = Value::unwrap(v)?,
            Field::ParentB => f.films.get_or_insert_default().parent_b = Value::unwrap(v)?,
            Field::LiquidFraction => f.liquid_fraction = Some(Value::unwrap(v)?),
        }
        Some(())
    }
}

impl Group {
    /// What its columns are called in messages ("the film columns").
    pub(super) fn noun(self) -> &'static str {
        match self {
            Group::Films => "film",
            Group::Liquid => "liquid",
        }
    }
    /// The frame's field that holds them.
    pub(super) fn field(self) -> &'static str {
        match self {
            Group::Films => "films",
            Group::Liquid => "liquid_fraction",
        }
    }
    /// Whether frame `f` has them.
    pub(super) fn in_frame(self, f: &BubbleFrame) -> bool {
        match self {
            Group::Films => f.films.is_some(),
            Group::Liquid => f.liquid_fraction.is_some(),
        }
    }
    /// The groups of the columns `declared`, each once.
    pub(super) fn of(declared: &[BubbleColumn]) -> Vec<Group> {
        let mut groups: Vec<Group> = vec![];
        for g in declared.iter().filter_map(BubbleColumn::group) {
            if !groups.contains(&g) {
                groups.push(g);
            }
        }
        groups
    }
}

/// Checks that the columns of each group among `present` (the optional columns of a file,
/// or of a writer) come together: all of those `declared`, or none. Names the first one
/// missing.
pub(super) fn check_together(
    declared: &[BubbleColumn],
    present: &[&BubbleColumn],
) -> Result<(), String> {
    for g in Group::of(declared) {
        let members: Vec<&BubbleColumn> =
            declared.iter().filter(|c| c.group() == Some(g)).collect();
        let has = |c: &&&BubbleColumn| present.iter().any(|p| p.name == c.name);
        let (with, without) = (members.iter().find(has), members.iter().find(|c| !has(c)));
        if let (Some(a), Some(b)) = (with, without) {
            let all: Vec<String> = members.iter().map(|c| format!("`{}`", c.name)).collect();
            let noun = g.noun();
            return Err(format!(
                "has the {noun} column `{}` but not `{}`: the {noun} columns {} come together",
                a.name,
                b.name,
                all.join(", ")
            ));
        }
    }
    Ok(())
}

/// The schema id of a file with the optional columns named in `optional` (declared in
/// [`COLUMNS`]; other names are ignored): the oldest minor version that has them all,
/// `foam.bubbles/1` for none. What [`BubblesMeta::schema`](super::BubblesMeta::schema)
/// must say for a file of a writer created with them.
pub fn written_schema(optional: &[&str]) -> String {
    let present: Vec<&BubbleColumn> = COLUMNS
        .iter()
        .filter(|c| c.is_optional() && optional.contains(&c.name))
        .collect();
    schema_of(&present)
}

/// The schema id of a file with the optional columns `present`.
pub(super) fn schema_of(present: &[&BubbleColumn]) -> String {
    let (family, v) = crate::version::parse(SCHEMA).expect("this build's schema id is well-formed");
    let minor = present
        .iter()
        .filter_map(|c| c.since_minor)
        .fold(0, u32::max);
    match minor {
        0 => format!("{family}/{}", v.major),
        m => format!("{family}/{}.{m}", v.major),
    }
}
