//! Where a key path is in the scenario text: its line, for an error message
//! (`model.body.mass_kg` → the line of `mass_kg` in `[model.body]`, or of the nearest
//! enclosing table when the key is not written because it has its default).

/// A place in the parsed document while following a key path.
#[derive(Clone, Copy)]
enum Node<'a> {
    Table(&'a toml_edit::Table),
    Item(&'a toml_edit::Item),
    Value(&'a toml_edit::Value),
}

impl<'a> Node<'a> {
    fn span(self) -> Option<std::ops::Range<usize>> {
        match self {
            Node::Table(t) => t.span(),
            Node::Item(i) => i.span(),
            Node::Value(v) => v.span(),
        }
    }
    fn child(self, name: &str) -> Option<Node<'a>> {
        match self {
            Node::Table(t) => t.get(name).map(Node::Item),
            Node::Item(toml_edit::Item::Table(t)) => t.get(name).map(Node::Item),
            Node::Item(toml_edit::Item::Value(v)) | Node::Value(v) => v.as_inline_table()?.get(name).map(Node::Value),
            Node::Item(_) => None,
        }
    }
    fn index(self, ix: usize) -> Option<Node<'a>> {
        match self {
            Node::Item(toml_edit::Item::ArrayOfTables(a)) => a.get(ix).map(Node::Table),
            Node::Item(toml_edit::Item::Value(v)) | Node::Value(v) => v.as_array()?.get(ix).map(Node::Value),
            _ => None,
        }
    }
}

/// The 1-based line of a dotted key path (`a.b[2].c`) in the parsed document: the deepest
/// part of the path that is written in the file.
pub(super) fn line_of(doc: &toml_edit::Document<&str>, text: &str, key: &str) -> Option<usize> {
    let mut node = Node::Table(doc.as_table());
    let mut best = None;
    for part in key.split('.') {
        let (name, index) = match part.split_once('[') {
            Some((nm, rest)) => (nm, rest.trim_end_matches(']').parse::<usize>().ok()),
            None => (part, None),
        };
        // A quoted key (`live.every."plant/truth"`) is its text without the quotes.
        let Some(next) = node.child(name.trim_matches('"')) else { break };
        node = next;
        best = node.span().or(best);
        if let Some(ix) = index {
            let Some(next) = node.index(ix) else { break };
            node = next;
            best = node.span().or(best);
        }
    }
    best.map(|s| line_at(text, s))
}

fn line_at(text: &str, span: std::ops::Range<usize>) -> usize {
    text[..span.start.min(text.len())].bytes().filter(|b| *b == b'\n').count() + 1
}
