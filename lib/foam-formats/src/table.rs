//! Columns declared once, and the Parquet helpers both formats read and write them with.
//!
//! A format declares its columns as a list of [`Column`]s (name, type, and for an optional
//! column the minor version that added it): `bubbles::COLUMNS`, `geometry::COLUMNS`. The
//! Arrow schema, the protobuf descriptor of the MCAP encoding, the schema pages' test and
//! the readers all work from that list. Adding an optional column is one line there; its
//! values travel in [`OptionalColumns`], and a reader returns `None` for a file without it.
//!
//! A format may pair each declaration with more of its own (where its frame type keeps
//! the column: `bubbles::BubbleColumn`); the helpers here take any list whose items
//! borrow as a [`Column`].
//!
//! Reading follows the versioning policy (`schemas/README.md`): a file's columns are
//! matched by name, each required column must be there with its type, an optional column
//! may be absent, and columns this build does not know are neither checked nor decoded.

use arrow_array::builder::OffsetBufferBuilder;
use arrow_array::cast::AsArray;
use arrow_array::types::{Float32Type, Float64Type, Int64Type, UInt32Type, UInt64Type};
use arrow_array::{
    Array, ArrayRef, Float32Array, Float64Array, Int64Array, ListArray, UInt32Array, UInt64Array,
};
use arrow_schema::{DataType, Field, FieldRef, Fields, Schema, SchemaRef};
use parquet::arrow::ProjectionMask;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::ParquetMetaData;
use parquet::file::properties::WriterProperties;
use std::borrow::Borrow;
use std::collections::BTreeMap;
use std::sync::Arc;

/// The type of a column.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ColumnType {
    UInt32,
    UInt64,
    Float32,
    Float64,
    /// A list of structs with these fields (each required, none null).
    List(&'static [Column]),
    /// A list of int64 values (none null), per row.
    ListInt64,
}

/// One column of a stage file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Column {
    pub name: &'static str,
    pub ty: ColumnType,
    /// `None`: required, in every file of the major version. `Some(m)`: optional, added in
    /// minor version `m`; a file may lack it, and in a file older than `m` a column of this
    /// name is not this one (it is ignored).
    pub since_minor: Option<u32>,
}

impl Column {
    pub const fn required(name: &'static str, ty: ColumnType) -> Column {
        Column {
            name,
            ty,
            since_minor: None,
        }
    }
    pub const fn optional(name: &'static str, ty: ColumnType, since_minor: u32) -> Column {
        Column {
            name,
            ty,
            since_minor: Some(since_minor),
        }
    }
    pub fn is_optional(&self) -> bool {
        self.since_minor.is_some()
    }
    /// Whether a file of minor version `minor` may hold this column.
    pub fn known_in(&self, minor: u32) -> bool {
        self.since_minor.is_none_or(|m| m <= minor)
    }
    /// The Arrow field (non-nullable).
    pub fn field(&self) -> Field {
        Field::new(self.name, self.ty.data_type(), false)
    }
}

impl ColumnType {
    pub fn data_type(self) -> DataType {
        match self {
            ColumnType::UInt32 => DataType::UInt32,
            ColumnType::UInt64 => DataType::UInt64,
            ColumnType::Float32 => DataType::Float32,
            ColumnType::Float64 => DataType::Float64,
            ColumnType::List(fields) => DataType::List(list_item(fields)),
            ColumnType::ListInt64 => DataType::List(int64_item()),
        }
    }
    /// Whether a file's column of type `t` can be read as this type: the same primitive
    /// type; for a list, a list of structs holding every field (by name, of its type;
    /// the item's name and fields this build does not know do not matter).
    fn accepts(self, t: &DataType) -> bool {
        match (self, t) {
            (ColumnType::List(fields), DataType::List(item)) => match item.data_type() {
                DataType::Struct(found) => fields.iter().all(|c| {
                    found
                        .iter()
                        .find(|f| f.name() == c.name)
                        .is_some_and(|f| c.ty.accepts(f.data_type()))
                }),
                _ => false,
            },
            (ColumnType::ListInt64, DataType::List(item)) => item.data_type() == &DataType::Int64,
            (ty, t) => ty.data_type() == *t,
        }
    }
}

/// The fields of a struct whose members are `columns`.
pub fn struct_fields(columns: &[Column]) -> Fields {
    Fields::from(columns.iter().map(Column::field).collect::<Vec<_>>())
}

/// The item of a list-of-structs column.
pub fn list_item(columns: &[Column]) -> FieldRef {
    Arc::new(Field::new_list_field(
        DataType::Struct(struct_fields(columns)),
        false,
    ))
}

/// The item of a list-of-int64 column.
fn int64_item() -> FieldRef {
    Arc::new(Field::new_list_field(DataType::Int64, false))
}

/// One list of int64 values per row, flat: row `i`'s values are
/// `values[offsets[i]..offsets[i + 1]]` (`offsets` starts at 0, one more than the rows).
#[derive(Clone, Debug, PartialEq)]
pub struct Int64Lists {
    pub offsets: Vec<u32>,
    pub values: Vec<i64>,
}

impl Default for Int64Lists {
    fn default() -> Self {
        Int64Lists {
            offsets: vec![0],
            values: vec![],
        }
    }
}

impl Int64Lists {
    /// The lists of rows given one by one.
    pub fn from_rows<'a>(rows: impl IntoIterator<Item = &'a [i64]>) -> Int64Lists {
        let mut l = Int64Lists::default();
        for r in rows {
            l.push(r);
        }
        l
    }
    pub fn push(&mut self, row: &[i64]) {
        self.values.extend_from_slice(row);
        self.offsets.push(self.values.len() as u32);
    }
    /// The number of rows.
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Row `i`'s values.
    pub fn row(&self, i: usize) -> &[i64] {
        &self.values[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }
    /// Whether the offsets start at 0, do not decrease and end at the values' length.
    pub fn is_consistent(&self) -> bool {
        self.offsets.first() == Some(&0)
            && self.offsets.windows(2).all(|w| w[0] <= w[1])
            && self.offsets.last().map(|&e| e as usize) == Some(self.values.len())
    }
    /// The Arrow column (the writer has checked that the offsets fit 32 bits).
    pub(crate) fn to_array(&self) -> ArrayRef {
        let mut offsets = OffsetBufferBuilder::<i32>::new(self.len());
        for w in self.offsets.windows(2) {
            offsets.push_length((w[1] - w[0]) as usize);
        }
        Arc::new(ListArray::new(
            int64_item(),
            offsets.finish(),
            Arc::new(Int64Array::from(self.values.clone())),
            None,
        ))
    }
    /// Appends the rows of `a`, a list-of-int64 column (any item name), refusing nulls and
    /// offsets that do not fit 32 bits.
    pub(crate) fn extend_from(&mut self, a: &dyn Array, name: &str) -> Result<(), String> {
        let list = a
            .as_list_opt::<i32>()
            .filter(|x| x.value_type() == DataType::Int64)
            .ok_or_else(|| format!("column `{name}` is {}, expected list<int64>", a.data_type()))?;
        if list.null_count() > 0 {
            return Err(format!("column `{name}` has null values"));
        }
        let items = list.values().as_primitive::<Int64Type>();
        if items.null_count() > 0 {
            return Err(format!("column `{name}` has null list items"));
        }
        let offsets = list.value_offsets();
        let (from, to) = (offsets[0], offsets[offsets.len() - 1]);
        if from < 0 || offsets.windows(2).any(|w| w[0] > w[1]) || to as usize > items.len() {
            return Err(format!("column `{name}`: list offsets are malformed"));
        }
        let (from, to) = (from as usize, to as usize);
        let old = self.values.len();
        if old + (to - from) > i32::MAX as usize {
            return Err(format!("column `{name}` holds more than 2^31 - 1 values"));
        }
        self.values.extend_from_slice(&items.values()[from..to]);
        self.offsets.extend(
            offsets[1..]
                .iter()
                .map(|&o| (old + o as usize - from) as u32),
        );
        Ok(())
    }
}

/// The values of one column of primitive type.
#[derive(Clone, Debug, PartialEq)]
pub enum Values {
    UInt32(Vec<u32>),
    UInt64(Vec<u64>),
    Float32(Vec<f32>),
    Float64(Vec<f64>),
}

impl Values {
    pub fn len(&self) -> usize {
        match self {
            Values::UInt32(v) => v.len(),
            Values::UInt64(v) => v.len(),
            Values::Float32(v) => v.len(),
            Values::Float64(v) => v.len(),
        }
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    pub fn column_type(&self) -> ColumnType {
        match self {
            Values::UInt32(_) => ColumnType::UInt32,
            Values::UInt64(_) => ColumnType::UInt64,
            Values::Float32(_) => ColumnType::Float32,
            Values::Float64(_) => ColumnType::Float64,
        }
    }
    /// No values of a primitive type (`None` for a list type).
    pub fn empty(ty: ColumnType) -> Option<Values> {
        Some(match ty {
            ColumnType::UInt32 => Values::UInt32(vec![]),
            ColumnType::UInt64 => Values::UInt64(vec![]),
            ColumnType::Float32 => Values::Float32(vec![]),
            ColumnType::Float64 => Values::Float64(vec![]),
            ColumnType::List(_) | ColumnType::ListInt64 => return None,
        })
    }
    pub(crate) fn to_array(&self) -> ArrayRef {
        match self {
            Values::UInt32(v) => Arc::new(UInt32Array::from(v.clone())),
            Values::UInt64(v) => Arc::new(UInt64Array::from(v.clone())),
            Values::Float32(v) => Arc::new(Float32Array::from(v.clone())),
            Values::Float64(v) => Arc::new(Float64Array::from(v.clone())),
        }
    }
    /// Appends the values of `a`, a column of this type without nulls.
    pub(crate) fn extend_from(&mut self, a: &dyn Array, name: &str) -> Result<(), String> {
        if a.null_count() > 0 {
            return Err(format!("column `{name}` has null values"));
        }
        if a.data_type() != &self.column_type().data_type() {
            return Err(format!(
                "column `{name}` is {}, expected {}",
                a.data_type(),
                self.column_type().data_type()
            ));
        }
        match self {
            Values::UInt32(v) => v.extend_from_slice(a.as_primitive::<UInt32Type>().values()),
            Values::UInt64(v) => v.extend_from_slice(a.as_primitive::<UInt64Type>().values()),
            Values::Float32(v) => v.extend_from_slice(a.as_primitive::<Float32Type>().values()),
            Values::Float64(v) => v.extend_from_slice(a.as_primitive::<Float64Type>().values()),
        }
        Ok(())
    }
}

/// A Rust type that an optional column's values can have.
pub trait Value: Copy + Sized {
    const TYPE: ColumnType;
    fn slice(v: &Values) -> Option<&[Self]>;
    fn unwrap(v: Values) -> Option<Vec<Self>>;
    fn wrap(v: Vec<Self>) -> Values;
}

macro_rules! value {
    ($t:ty, $variant:ident) => {
        impl Value for $t {
            const TYPE: ColumnType = ColumnType::$variant;
            fn slice(v: &Values) -> Option<&[Self]> {
                match v {
                    Values::$variant(x) => Some(x),
                    _ => None,
                }
            }
            fn unwrap(v: Values) -> Option<Vec<Self>> {
                match v {
                    Values::$variant(x) => Some(x),
                    _ => None,
                }
            }
            fn wrap(v: Vec<Self>) -> Values {
                Values::$variant(v)
            }
        }
    };
}
value!(u32, UInt32);
value!(u64, UInt64);
value!(f32, Float32);
value!(f64, Float64);

/// The optional columns of one frame, by name: those a file has (read), or those to write.
/// A column that is not here is absent: the file has none (an older file, or a writer that
/// had no values), and the next stage falls back.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OptionalColumns {
    columns: BTreeMap<String, Values>,
    /// The list columns (each name in one map only).
    lists: BTreeMap<String, Int64Lists>,
}

impl OptionalColumns {
    pub fn new() -> OptionalColumns {
        OptionalColumns::default()
    }
    /// Sets a column's values (one per row).
    pub fn insert<T: Value>(&mut self, name: &str, values: Vec<T>) {
        self.lists.remove(name);
        self.columns.insert(name.to_string(), T::wrap(values));
    }
    /// Sets a list column's values (one list per row).
    pub fn insert_lists(&mut self, name: &str, lists: Int64Lists) {
        self.columns.remove(name);
        self.lists.insert(name.to_string(), lists);
    }
    /// A list column's values, `None` when the file does not have it.
    pub fn get_lists(&self, name: &str) -> Option<&Int64Lists> {
        self.lists.get(name)
    }
    /// Takes a list column's values out, `None` when the file does not have it.
    pub fn take_lists(&mut self, name: &str) -> Option<Int64Lists> {
        self.lists.remove(name)
    }
    pub(crate) fn insert_values(&mut self, name: &str, values: Values) {
        self.lists.remove(name);
        self.columns.insert(name.to_string(), values);
    }
    /// The column's values, `None` when the file does not have it (or they are of
    /// another type than `T`).
    pub fn get<T: Value>(&self, name: &str) -> Option<&[T]> {
        self.columns.get(name).and_then(T::slice)
    }
    /// Takes the column's values out, `None` when the file does not have it.
    pub fn take<T: Value>(&mut self, name: &str) -> Option<Vec<T>> {
        match self.columns.remove(name) {
            Some(v) if v.column_type() == T::TYPE => T::unwrap(v),
            Some(v) => {
                self.columns.insert(name.to_string(), v);
                None
            }
            None => None,
        }
    }
    pub fn values(&self, name: &str) -> Option<&Values> {
        self.columns.get(name)
    }
    /// A column's Arrow array, of either kind.
    pub(crate) fn array(&self, name: &str) -> Option<ArrayRef> {
        match self.columns.get(name) {
            Some(v) => Some(v.to_array()),
            None => self.lists.get(name).map(Int64Lists::to_array),
        }
    }
    /// The columns' names, primitive ones first.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.columns
            .keys()
            .chain(self.lists.keys())
            .map(String::as_str)
    }
    pub fn is_empty(&self) -> bool {
        self.columns.is_empty() && self.lists.is_empty()
    }
    /// Checks what a writer is given: every column is a declared optional one of its
    /// type, with one value per row. Returns the declared columns present, in order.
    pub(crate) fn check<C: Borrow<Column>>(
        &self,
        declared: &'static [C],
        rows: usize,
    ) -> Result<Vec<&'static C>, String> {
        let typed = self
            .columns
            .iter()
            .map(|(n, v)| (n, v.column_type(), v.len()))
            .chain(
                self.lists
                    .iter()
                    .map(|(n, l)| (n, ColumnType::ListInt64, l.len())),
            );
        for (name, ty, len) in typed {
            let c = declared
                .iter()
                .map(Borrow::borrow)
                .find(|c: &&Column| c.name == name && c.is_optional())
                .ok_or_else(|| format!("`{name}` is not an optional column of this schema"))?;
            if c.ty != ty {
                return Err(format!(
                    "optional column `{name}` is {ty:?}, expected {:?}",
                    c.ty
                ));
            }
            if len != rows {
                return Err(format!(
                    "optional column `{name}` has {len} values for {rows} rows"
                ));
            }
        }
        if let Some((name, l)) = self
            .lists
            .iter()
            .find(|(_, l)| !l.is_consistent() || l.values.len() > i32::MAX as usize)
        {
            return Err(format!(
                "optional column `{name}`: list offsets that do not start at 0, decrease or \
                 do not end at its {} values (at most 2^31 - 1)",
                l.values.len()
            ));
        }
        Ok(declared
            .iter()
            .filter(|c| {
                let name = (*c).borrow().name;
                self.columns.contains_key(name) || self.lists.contains_key(name)
            })
            .collect())
    }
}

/// The Arrow schema of a file with the required columns of `declared` and the optional
/// ones in `optional`, in declaration order.
pub(crate) fn arrow_schema<C: Borrow<Column>>(declared: &[C], optional: &[&C]) -> SchemaRef {
    let has =
        |c: &Column| !c.is_optional() || optional.iter().any(|o| (*o).borrow().name == c.name);
    Arc::new(Schema::new(
        declared
            .iter()
            .map(Borrow::borrow)
            .filter(|c| has(c))
            .map(Column::field)
            .collect::<Vec<_>>(),
    ))
}

/// What every stage file's Parquet writer uses: zstd level 3, no timestamps, the given
/// `created_by`, at most `row_group_rows` rows a row group.
pub(crate) fn writer_properties(created_by: String, row_group_rows: usize) -> WriterProperties {
    WriterProperties::builder()
        .set_compression(Compression::ZSTD(
            ZstdLevel::try_new(3).expect("valid level"),
        ))
        .set_created_by(created_by)
        .set_max_row_group_row_count(Some(row_group_rows))
        .build()
}

/// The value of a key of the file's key-value metadata.
pub(crate) fn key_value<'a>(md: &'a ParquetMetaData, key: &str) -> Option<&'a str> {
    md.file_metadata()
        .key_value_metadata()?
        .iter()
        .find(|k| k.key == key)?
        .value
        .as_deref()
}

/// The declared columns a file has, matched by name.
#[derive(Debug)]
pub(crate) struct FileColumns<C: 'static = Column> {
    /// Their top-level positions in the file, ascending: what to decode.
    pub roots: Vec<usize>,
    /// The optional columns the file has, in declaration order.
    pub optional: Vec<&'static C>,
}

/// Matches a file's columns against `declared` for a file of minor version `minor`: every
/// required column must be there with its type, an optional one may be absent; columns
/// this build does not know (other names, or optional columns newer than the file) are
/// ignored.
pub(crate) fn match_columns<C: Borrow<Column>>(
    file: &Schema,
    declared: &'static [C],
    minor: u32,
) -> Result<FileColumns<C>, String> {
    let mut roots = vec![];
    let mut optional = vec![];
    for d in declared.iter().filter(|c| (*c).borrow().known_in(minor)) {
        let c: &Column = d.borrow();
        match file.index_of(c.name) {
            Ok(i) => {
                let t = file.field(i).data_type();
                if !c.ty.accepts(t) {
                    return Err(format!(
                        "column `{}` is {t}, expected {}",
                        c.name,
                        c.ty.data_type()
                    ));
                }
                roots.push(i);
                if c.is_optional() {
                    optional.push(d);
                }
            }
            Err(_) if c.is_optional() => {}
            Err(_) => {
                let names: Vec<&str> = file.fields().iter().map(|f| f.name().as_str()).collect();
                let want: Vec<&str> = declared
                    .iter()
                    .map(Borrow::borrow)
                    .filter(|c: &&Column| !c.is_optional())
                    .map(|c| c.name)
                    .collect();
                return Err(format!(
                    "has no `{}` column (its columns are {names:?}, expected at least {want:?})",
                    c.name
                ));
            }
        }
    }
    roots.sort_unstable();
    Ok(FileColumns { roots, optional })
}

impl<C: Borrow<Column>> FileColumns<C> {
    /// The projection that decodes only these columns.
    pub fn mask(&self, md: &ParquetMetaData) -> ProjectionMask {
        ProjectionMask::roots(
            md.file_metadata().schema_descr(),
            self.roots.iter().copied(),
        )
    }
    /// The leaf columns (Parquet's physical columns) of these columns.
    pub fn leaves(&self, md: &ParquetMetaData) -> Vec<usize> {
        let d = md.file_metadata().schema_descr();
        (0..d.num_columns())
            .filter(|&l| self.roots.contains(&d.get_column_root_idx(l)))
            .collect()
    }
    /// Empty values for each optional column present.
    pub fn empty_optional(&self) -> OptionalColumns {
        let mut o = OptionalColumns::new();
        for c in self.optional.iter().map(|c| (*c).borrow()) {
            match Values::empty(c.ty) {
                Some(v) => o.insert_values(c.name, v),
                None if c.ty == ColumnType::ListInt64 => {
                    o.insert_lists(c.name, Int64Lists::default())
                }
                None => {}
            }
        }
        o
    }
}

/// Appends a decoded batch's optional columns to `into` (made by
/// [`FileColumns::empty_optional`]).
pub(crate) fn append_optional(
    into: &mut OptionalColumns,
    get: impl Fn(&str) -> Option<ArrayRef>,
) -> Result<(), String> {
    for (name, v) in into.columns.iter_mut() {
        let a = get(name).ok_or_else(|| format!("column `{name}` missing"))?;
        v.extend_from(a.as_ref(), name)?;
    }
    for (name, l) in into.lists.iter_mut() {
        let a = get(name).ok_or_else(|| format!("column `{name}` missing"))?;
        l.extend_from(a.as_ref(), name)?;
    }
    Ok(())
}

/// A decoded column of Arrow type `T` by name, without nulls.
pub(crate) fn column<'a, T: Array + 'static>(
    array: Option<&'a ArrayRef>,
    name: &str,
) -> Result<&'a T, String> {
    let a = array
        .and_then(|c| c.as_any().downcast_ref::<T>())
        .ok_or_else(|| format!("column `{name}` missing or of the wrong type"))?;
    if a.null_count() > 0 {
        return Err(format!("column `{name}` has null values"));
    }
    Ok(a)
}

/// The rows of row group `g` as the footer states them.
pub(crate) fn group_rows(md: &ParquetMetaData, g: usize) -> Result<u64, String> {
    let rg = md
        .row_groups()
        .get(g)
        .ok_or_else(|| format!("no row group {g}: truncated?"))?;
    u64::try_from(rg.num_rows()).map_err(|_| format!("row group {g} claims a negative row count"))
}

/// Checks that the footer's row counts (the file's, and the sum of its row groups') are
/// `rows`, and that `rows` is at most `max`, before anything is decoded.
pub(crate) fn check_total_rows(md: &ParquetMetaData, rows: u64, max: u64) -> Result<(), String> {
    if rows > max {
        return Err(format!(
            "claims {rows} rows, more than a reader accepts ({max})"
        ));
    }
    let file = md.file_metadata().num_rows();
    let groups = (0..md.num_row_groups())
        .map(|g| group_rows(md, g))
        .try_fold(0u64, |s, r| r.map(|r| s.saturating_add(r)))?;
    if u64::try_from(file) != Ok(rows) || groups != rows {
        return Err(format!(
            "the file holds {file} rows ({groups} in its row groups), its metadata says {rows}: truncated or altered?"
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const ITEM: [Column; 2] = [
        Column::required("a", ColumnType::Float64),
        Column::required("b", ColumnType::UInt32),
    ];
    static DECLARED: [Column; 4] = [
        Column::required("id", ColumnType::UInt64),
        Column::required("items", ColumnType::List(&ITEM)),
        Column::optional("thickness", ColumnType::Float32, 1),
        Column::optional("parent", ColumnType::UInt64, 2),
    ];

    fn schema(fields: Vec<Field>) -> Schema {
        Schema::new(fields)
    }

    #[test]
    fn columns_match_by_name_required_checked_optional_and_unknown_tolerated() {
        let id = || Field::new("id", DataType::UInt64, false);
        let items = || DECLARED[1].field();
        let extra = || Field::new("note", DataType::Utf8, true);
        let thick = || Field::new("thickness", DataType::Float32, false);
        // The oldest file, in another order, with an unknown column.
        let m = match_columns(&schema(vec![extra(), items(), id()]), &DECLARED, 0).unwrap();
        assert_eq!((m.roots, m.optional.len()), (vec![1, 2], 0));
        // An optional column in a file of its version is read; in an older file it is not
        // this column and is ignored.
        let s = schema(vec![id(), items(), thick(), extra()]);
        let m = match_columns(&s, &DECLARED, 1).unwrap();
        assert_eq!((m.roots, m.optional[0].name), (vec![0, 1, 2], "thickness"));
        assert_eq!(match_columns(&s, &DECLARED, 0).unwrap().roots, vec![0, 1]);
        // A list item with an extra field and another item name still reads.
        let item = Field::new(
            "element",
            DataType::Struct(Fields::from(vec![
                Field::new("z", DataType::Utf8, true),
                Field::new("b", DataType::UInt32, true),
                Field::new("a", DataType::Float64, true),
            ])),
            true,
        );
        let s = schema(vec![
            id(),
            Field::new("items", DataType::List(Arc::new(item)), true),
        ]);
        assert!(match_columns(&s, &DECLARED, 0).is_ok());
        // Missing or mistyped required columns, mistyped optional ones: refused.
        let e = match_columns(&schema(vec![id()]), &DECLARED, 0).unwrap_err();
        assert!(e.contains("no `items` column"), "{e}");
        let wrong = Field::new("id", DataType::Float64, false);
        let e = match_columns(&schema(vec![wrong, items()]), &DECLARED, 0).unwrap_err();
        assert_eq!(e, "column `id` is Float64, expected UInt64");
        let wrong = Field::new("thickness", DataType::Utf8, false);
        let e = match_columns(&schema(vec![id(), items(), wrong]), &DECLARED, 3).unwrap_err();
        assert!(e.starts_with("column `thickness` is Utf8"), "{e}");
    }

    #[test]
    fn optional_columns_are_typed_and_checked_against_the_declaration() {
        let mut o = OptionalColumns::new();
        o.insert("thickness", vec![1.5f32, 2.5]);
        assert_eq!(o.get::<f32>("thickness"), Some(&[1.5f32, 2.5][..]));
        assert_eq!(o.get::<f64>("thickness"), None);
        assert_eq!(o.take::<f64>("thickness"), None, "another type stays");
        assert_eq!(o.check(&DECLARED, 2).unwrap()[0].name, "thickness");
        assert!(o
            .check(&DECLARED, 3)
            .unwrap_err()
            .contains("2 values for 3 rows"));
        assert_eq!(o.take::<f32>("thickness"), Some(vec![1.5, 2.5]));
        assert!(o.is_empty());
        o.insert("parent", vec![1.0f64]);
        assert!(o
            .check(&DECLARED, 1)
            .unwrap_err()
            .contains("expected UInt64"));
        let mut o = OptionalColumns::new();
        o.insert("id", vec![1u64]);
        assert!(o
            .check(&DECLARED, 1)
            .unwrap_err()
            .contains("not an optional column"));
        let s = arrow_schema(&DECLARED, &[&DECLARED[3]]);
        let names: Vec<_> = s.fields().iter().map(|f| f.name().as_str()).collect();
        assert_eq!(names, ["id", "items", "parent"]);
    }

    #[test]
    fn values_refuse_nulls_and_other_types() {
        let mut v = Values::empty(ColumnType::Float64).unwrap();
        v.extend_from(&Float64Array::from(vec![1.0, 2.0]), "x")
            .unwrap();
        assert_eq!(v, Values::Float64(vec![1.0, 2.0]));
        let e = v.extend_from(&Float64Array::from(vec![Some(1.0), None]), "x");
        assert_eq!(e.unwrap_err(), "column `x` has null values");
        let e = v.extend_from(&UInt32Array::from(vec![1]), "x");
        assert_eq!(e.unwrap_err(), "column `x` is UInt32, expected Float64");
        let a: ArrayRef = Arc::new(Float64Array::from(vec![Some(1.0), None]));
        assert!(column::<Float64Array>(Some(&a), "x")
            .unwrap_err()
            .contains("null"));
        assert!(column::<UInt32Array>(Some(&a), "x")
            .unwrap_err()
            .contains("wrong type"));
        assert!(column::<UInt32Array>(None, "x")
            .unwrap_err()
            .contains("missing"));
    }
}
