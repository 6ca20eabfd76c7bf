//! Small HDF5 helpers shared by the writer and the readers: every call names the file and
//! the object in its error.

use std::path::Path;
use std::str::FromStr;

use hdf5::types::VarLenUnicode;
use hdf5::H5Type;

use crate::RecorderError;

/// HDF5 path of `name` inside the group at `parent`.
pub(crate) fn join(parent: &str, name: &str) -> String {
    if parent == "/" {
        format!("/{name}")
    } else {
        format!("{parent}/{name}")
    }
}

pub(crate) fn h5err(
    file: &Path,
    object: &str,
    action: impl Into<String>,
) -> impl FnOnce(hdf5::Error) -> RecorderError {
    let file = file.to_path_buf();
    let object = object.to_string();
    let action = action.into();
    move |error| RecorderError::Hdf5 {
        file,
        object,
        action,
        error,
    }
}

pub(crate) fn invalid(file: &Path, object: &str, reason: impl Into<String>) -> RecorderError {
    RecorderError::Invalid {
        file: file.to_path_buf(),
        object: object.to_string(),
        reason: reason.into(),
    }
}

pub(crate) fn not_found(file: &Path, object: &str, reason: impl Into<String>) -> RecorderError {
    RecorderError::NotFound {
        file: file.to_path_buf(),
        object: object.to_string(),
        reason: reason.into(),
    }
}

pub(crate) fn malformed(file: &Path, object: &str, reason: impl Into<String>) -> RecorderError {
    RecorderError::Malformed {
        file: file.to_path_buf(),
        object: object.to_string(),
        reason: reason.into(),
    }
}

/// Checks that `name` can be one HDF5 link name (a field, a boundary tag).
pub(crate) fn check_link_name(file: &Path, object: &str, name: &str) -> Result<(), RecorderError> {
    if name.is_empty() || name == "." || name.contains('/') || name.contains('\0') {
        return Err(invalid(
            file,
            object,
            format!("{name:?} cannot be an HDF5 object name (empty, \".\", or with '/' or NUL)"),
        ));
    }
    Ok(())
}

fn varlen(file: &Path, object: &str, what: &str, s: &str) -> Result<VarLenUnicode, RecorderError> {
    VarLenUnicode::from_str(s)
        .map_err(|e| invalid(file, object, format!("{what} cannot be stored: {e}")))
}

/// Writes a scalar attribute.
pub(crate) fn attr<T: H5Type>(
    file: &Path,
    object: &str,
    loc: &hdf5::Location,
    name: &str,
    value: T,
) -> Result<(), RecorderError> {
    loc.new_attr::<T>()
        .shape(())
        .create(name)
        .and_then(|a| a.write_scalar(&value))
        .map_err(h5err(file, object, format!("writing attribute {name}")))
}

/// Writes a string attribute (variable-length UTF-8).
pub(crate) fn attr_str(
    file: &Path,
    object: &str,
    loc: &hdf5::Location,
    name: &str,
    value: &str,
) -> Result<(), RecorderError> {
    let v = varlen(file, object, &format!("attribute {name}"), value)?;
    attr(file, object, loc, name, v)
}

/// Writes a 1-D string array attribute.
pub(crate) fn attr_strs(
    file: &Path,
    object: &str,
    loc: &hdf5::Location,
    name: &str,
    values: &[String],
) -> Result<(), RecorderError> {
    let v = values
        .iter()
        .map(|s| varlen(file, object, &format!("attribute {name}"), s))
        .collect::<Result<Vec<_>, _>>()?;
    let a = loc
        .new_attr::<VarLenUnicode>()
        .shape([v.len()])
        .create(name)
        .map_err(h5err(file, object, format!("creating attribute {name}")))?;
    if !v.is_empty() {
        a.write_raw(&v)
            .map_err(h5err(file, object, format!("writing attribute {name}")))?;
    }
    Ok(())
}

/// Creates a fixed-shape dataset `parent_path/name` holding `data` (row-major for `shape`).
pub(crate) fn dataset<T: H5Type>(
    file: &Path,
    parent: &hdf5::Group,
    parent_path: &str,
    name: &str,
    shape: &[usize],
    data: &[T],
) -> Result<(hdf5::Dataset, String), RecorderError> {
    let path = join(parent_path, name);
    debug_assert_eq!(shape.iter().product::<usize>(), data.len());
    let ds = parent
        .new_dataset::<T>()
        .shape(shape)
        .create(name)
        .map_err(h5err(file, &path, "creating the dataset"))?;
    if !data.is_empty() {
        ds.write_raw(data)
            .map_err(h5err(file, &path, "writing the dataset"))?;
    }
    Ok((ds, path))
}

/// Creates group `parent_path/name`.
pub(crate) fn group(
    file: &Path,
    parent: &hdf5::Group,
    parent_path: &str,
    name: &str,
) -> Result<(hdf5::Group, String), RecorderError> {
    let path = join(parent_path, name);
    let g = parent
        .create_group(name)
        .map_err(h5err(file, &path, "creating the group"))?;
    Ok((g, path))
}

// ---- reading ----

pub(crate) fn open_group(
    file: &Path,
    parent: &hdf5::Group,
    parent_path: &str,
    name: &str,
) -> Result<(hdf5::Group, String), RecorderError> {
    let path = join(parent_path, name);
    if !parent.link_exists(name) {
        return Err(not_found(file, &path, "no such group"));
    }
    let g = parent
        .group(name)
        .map_err(h5err(file, &path, "opening the group"))?;
    Ok((g, path))
}

pub(crate) fn open_dataset(
    file: &Path,
    parent: &hdf5::Group,
    parent_path: &str,
    name: &str,
) -> Result<(hdf5::Dataset, String), RecorderError> {
    let path = join(parent_path, name);
    if !parent.link_exists(name) {
        return Err(not_found(file, &path, "no such dataset"));
    }
    let d = parent
        .dataset(name)
        .map_err(h5err(file, &path, "opening the dataset"))?;
    Ok((d, path))
}

/// Reads a whole dataset in memory order, with its shape.
pub(crate) fn read_data<T: H5Type>(
    file: &Path,
    object: &str,
    ds: &hdf5::Dataset,
) -> Result<(Vec<T>, Vec<usize>), RecorderError> {
    let shape = ds.shape();
    if shape.iter().product::<usize>() == 0 {
        return Ok((Vec::new(), shape));
    }
    let v = ds
        .read_raw::<T>()
        .map_err(h5err(file, object, "reading the dataset"))?;
    Ok((v, shape))
}

fn open_attr(
    file: &Path,
    object: &str,
    loc: &hdf5::Location,
    name: &str,
) -> Result<hdf5::Attribute, RecorderError> {
    let names = loc
        .attr_names()
        .map_err(h5err(file, object, "listing the attributes"))?;
    if !names.iter().any(|n| n == name) {
        return Err(malformed(
            file,
            object,
            format!("attribute {name} is missing"),
        ));
    }
    loc.attr(name)
        .map_err(h5err(file, object, format!("opening attribute {name}")))
}

/// Reads a scalar attribute.
pub(crate) fn read_attr<T: H5Type>(
    file: &Path,
    object: &str,
    loc: &hdf5::Location,
    name: &str,
) -> Result<T, RecorderError> {
    open_attr(file, object, loc, name)?
        .read_scalar::<T>()
        .map_err(h5err(file, object, format!("reading attribute {name}")))
}

pub(crate) fn read_attr_str(
    file: &Path,
    object: &str,
    loc: &hdf5::Location,
    name: &str,
) -> Result<String, RecorderError> {
    Ok(read_attr::<VarLenUnicode>(file, object, loc, name)?
        .as_str()
        .to_string())
}

pub(crate) fn read_attr_strs(
    file: &Path,
    object: &str,
    loc: &hdf5::Location,
    name: &str,
) -> Result<Vec<String>, RecorderError> {
    let a = open_attr(file, object, loc, name)?;
    if a.size() == 0 {
        return Ok(Vec::new());
    }
    Ok(a.read_raw::<VarLenUnicode>()
        .map_err(h5err(file, object, format!("reading attribute {name}")))?
        .into_iter()
        .map(|s| s.as_str().to_string())
        .collect())
}

/// Names of the members of a group whose names are `%08d` windows, sorted.
pub(crate) fn window_members(
    file: &Path,
    object: &str,
    g: &hdf5::Group,
) -> Result<Vec<u64>, RecorderError> {
    let mut w = g
        .member_names()
        .map_err(h5err(file, object, "listing the members"))?
        .iter()
        .map(|n| {
            n.parse::<u64>().map_err(|_| {
                malformed(
                    file,
                    &join(object, n),
                    "the member name is not a window number",
                )
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    w.sort_unstable();
    Ok(w)
}
