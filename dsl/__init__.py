"""The venue spec language: YAML layout, the Lark expression grammar, the checked :class:`~dsl.spec.Spec`."""
