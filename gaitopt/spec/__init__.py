"""GR(1) specifications: the data model, the parser of the spec language, interchange formats."""
