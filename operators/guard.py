"""One guarded path for every change to the user's data: check, write, and on any error put back.

:func:`change` runs ``check()`` first — it refuses with a ``ValueError`` and nothing is written —
then ``write()``. Every write helper of the glue says what it is about to change, through this
module, before it changes it:

* :func:`keep` — an existing datablock (an object is kept together with its data): it is copied;
* :func:`keep_property` — one ID property of a datablock that is not worth copying (a scene flag);
* :func:`keep_value` — one pointer or value of a struct (``scene.world``);
* :func:`remove` — a datablock to delete: renamed out of the way at once, deleted only once the
  change has finished (a deletion cannot be undone, and it would unlink the kept copies' references).

If anything raises during the change, everything kept is put back — each copy takes its
original's place everywhere (``ID.user_remap``: objects in collections, parents, modifiers'
targets, material slots, selection and the active object) under its original name — every ID
property kept gets its value back, and every datablock created since the start (PRT material
copies, texel images, node groups, applied meshes) is removed; then the exception goes on to the
operator, which reports it. A change that finishes removes the copies and does the deletions.

A write helper called with no change running raises (:func:`current`): there is no other path.
A change may span several steps with the event loop in between (the modal bake: its fixes, then
its writes): :class:`Change` ``.step()`` each, ``.finish()`` the last one or ``.abandon()``.
"""

from __future__ import annotations

import contextlib

KEEP_PREFIX = ".prt keep "  # names of the copies while a change runs (hidden: a leading dot)
CREATED = ("objects", "meshes", "materials", "node_groups", "images", "worlds", "texts")  # removal order
_TYPES = {"objects": "Object", "meshes": "Mesh", "materials": "Material", "node_groups": "NodeTree",
          "images": "Image", "worlds": "World", "texts": "Text"}
_MISSING = object()
_active: list = []  # the journals of the steps running now, innermost last
fail_after_write = False  # tests: raise once a change's writes are done, to prove all of it is put back


class InjectedFailure(RuntimeError):
    pass


class Journal:
    """What one change has kept, deferred and found existing at its start."""

    def __init__(self):
        import bpy

        self._before = {c: {i.session_uid for i in getattr(bpy.data, c)} for c in CREATED}
        self._active = [(layer, layer.objects.active.name if layer.objects.active else None)
                        for scene in bpy.data.scenes for layer in scene.view_layers]
        self._kept: dict = {}  # session_uid → (original, copy, original name)
        self._properties: dict = {}  # (pointer, key) → (ID or property group, key, value or _MISSING)
        self._values: dict = {}  # (struct pointer, attribute) → (struct, attribute, value)
        self._removed: list = []  # (ID, its name)

    def keep(self, id_) -> None:
        if id_ is None or id_.session_uid in self._kept or id_.library is not None:
            return  # linked data is never written, so never kept
        collection = _collection_name(id_)
        if id_.session_uid not in self._before[collection]:
            return  # made by this change: removed if it fails
        data = getattr(id_, "data", None) if collection == "objects" else None
        if data is not None:
            self.keep(data)
        tree = id_ if collection == "node_groups" else getattr(id_, "node_tree", None)
        for group in _groups_in(tree):  # rebuilt groups change the sockets of every node using them
            self.keep(group)
        copy = id_.copy()
        copy.name = KEEP_PREFIX + id_.name
        if data is not None and data.session_uid in self._kept:
            copy.data = self._kept[data.session_uid][1]  # the copy holds the kept data, not a second user
        copied_tree = copy if tree is id_ else getattr(copy, "node_tree", None)
        for node in _group_nodes(copied_tree):
            if node.node_tree.session_uid in self._kept:
                node.node_tree = self._kept[node.node_tree.session_uid][1]
        self._kept[id_.session_uid] = (id_, copy, id_.name)

    def keep_property(self, id_, key: str) -> None:
        token = (id_.as_pointer(), key)
        if token not in self._properties:
            value = id_.get(key, _MISSING)
            self._properties[token] = (id_, key, value.to_dict() if hasattr(value, "to_dict") else value)

    def keep_value(self, owner, attribute: str) -> None:
        token = (owner.as_pointer(), attribute)
        if token not in self._values:
            import bpy

            value = getattr(owner, attribute)
            if not isinstance(value, (str, bpy.types.ID)) and hasattr(value, "__iter__"):
                value = tuple(value)  # an array property reads as a live view: keep its values
            self._values[token] = (owner, attribute, value)

    def remove(self, id_) -> None:
        if all(r.session_uid != id_.session_uid for r, _ in self._removed):
            self._removed.append((id_, id_.name))
            id_.name = ".prt removed " + id_.name  # its name is free at once (a new one may take it)

    def put_back(self) -> None:
        """Undo the change: every kept datablock and property as it was, every created one removed."""
        import bpy

        copies = {copy.session_uid for _original, copy, _name in self._kept.values()}
        created = [i for name in CREATED for i in getattr(bpy.data, name)
                   if i.session_uid not in self._before[name] and i.session_uid not in copies]
        for id_ in created:
            id_.name = ".prt created " + id_.name  # their names are free for what comes back
        for id_, name in self._removed:
            with contextlib.suppress(ReferenceError):
                id_.name = name
        for owner, attribute, value in self._values.values():  # while their owners are all alive
            setattr(owner, attribute, value)
        for id_, key, value in self._properties.values():
            if value is _MISSING:
                id_.pop(key, None)
            else:
                id_[key] = value
        for original, copy, name in reversed(list(self._kept.values())):
            collection = getattr(bpy.data, _collection_name(original))
            original.user_remap(copy)
            collection.remove(original)
            copy.name = name
        for layer, name in self._active:
            layer.objects.active = bpy.data.objects.get(name) if name else None
        for id_ in created:  # objects first (CREATED's order): nothing restored uses them any more
            with contextlib.suppress(ReferenceError):
                getattr(bpy.data, _collection_name(id_)).remove(id_)
        self._clear()

    def drop(self) -> None:
        """The change is done: remove the copies, then delete what the change removed."""
        import bpy

        for _original, copy, _name in reversed(list(self._kept.values())):  # an object before its data
            getattr(bpy.data, _collection_name(copy)).remove(copy)
        for id_, _name in self._removed:
            with contextlib.suppress(ReferenceError):  # already gone with something else
                getattr(bpy.data, _collection_name(id_)).remove(id_)
        self._clear()

    def _clear(self) -> None:
        self._kept.clear()
        self._properties.clear()
        self._values.clear()
        self._removed.clear()


def _group_nodes(tree) -> list:
    return [n for n in tree.nodes if getattr(n, "node_tree", None) is not None] if tree is not None else []


def _groups_in(tree) -> list:
    return list({n.node_tree.session_uid: n.node_tree for n in _group_nodes(tree)}.values())


def _collection_name(id_) -> str:
    import bpy

    return next(c for c in CREATED if isinstance(id_, getattr(bpy.types, _TYPES[c])))


def is_kept_copy(id_) -> bool:
    """Is ``id_`` a running change's copy (never a bake, a user or an occluder of its own)?"""
    return id_.name.startswith(KEEP_PREFIX)


def users(id_) -> int:
    """``id_.users`` less the references of a running change's copies (which keep what they copied)
    and of what it removes (deleted once it finishes)."""
    import bpy

    if not _active:
        return id_.users
    removed = {r.session_uid for journal in _active for r, _name in journal._removed}
    gone = [u for u in bpy.data.user_map(subset=[id_]).get(id_, ()) if is_kept_copy(u) or u.session_uid in removed]
    return id_.users - len(gone)


def unused(id_) -> bool:
    """Is every ID that uses ``id_`` a running change's copy or removed by it (an image its removed
    node group reads through many Image Texture nodes: each node a user, one group)?"""
    import bpy

    if not _active:
        return id_.users == 0
    removed = {r.session_uid for journal in _active for r, _name in journal._removed}
    return all(is_kept_copy(u) or u.session_uid in removed for u in bpy.data.user_map(subset=[id_]).get(id_, ()))


def current() -> Journal:
    if not _active:
        raise RuntimeError("PRT Bake tried to change user data outside a guarded change (a bug: please report it)")
    return _active[-1]


def keep(*ids) -> None:
    """Before changing each of ``ids``: copy it, to put it back if the change fails."""
    journal = current()
    for id_ in ids:
        journal.keep(id_)


def keep_property(id_, key: str) -> None:
    current().keep_property(id_, key)


def keep_value(owner, attribute: str) -> None:
    current().keep_value(owner, attribute)


def remove(id_) -> None:
    """Delete ``id_`` once the change has finished (never if it fails)."""
    current().remove(id_)


class Change:
    """One change to user data, in one or more steps."""

    def __init__(self):
        self.journal = Journal()
        self.open = True

    @contextlib.contextmanager
    def step(self):
        """Writes of one step; any error puts the whole change back (and closes it)."""
        if not self.open:
            raise RuntimeError("this change is closed")
        _active.append(self.journal)
        try:
            yield self.journal
        except BaseException:
            self.abandon()
            raise
        finally:
            _active.remove(self.journal)

    def finish(self, write):
        """The last step: ``write()``, then the copies go; returns what ``write`` returns."""
        with self.step():
            result = write()
            if fail_after_write:
                raise InjectedFailure("injected failure after the writes (test)")
        self.journal.drop()
        self.open = False
        return result

    def abandon(self) -> None:
        """Put back everything this change did."""
        if self.open:
            self.open = False
            self.journal.put_back()


def change(write, check=None):
    """``check()`` then ``write()``, all or nothing; returns what ``write`` returns. Inside a
    running change it is part of that one (put back with it if the outer change fails)."""
    if check is not None:
        check()
    if _active:
        return write()
    return Change().finish(write)
