"""Text pipeline of T2M (paper §3.1): caption -> tokens -> word vectors + POS one-hots.

- ``tokenize``: HumanML3D token conventions and the choice of tagger (learned or spaCy);
- ``tagger``: the default offline tagger learned from a dataset's tagged captions;
- ``lexicon``: function words, irregular forms and suffix rules for unseen words;
- ``pos``: the official 15-way POS one-hot with the five motion-word categories;
- ``vectors``: GloVe text / official our_vab readers and the PPMI+SVD stand-in for GloVe;
- ``caption``: caption -> (word_emb (L, E), pos_onehot (L, P), cap_len), official framing.
"""

from t2mlab.text.caption import (
    MAX_TEXT_LEN,
    EncodedText,
    collate_captions,
    describe_tokens,
    describe_unknown,
    encode_caption,
    encode_text,
    frame_tokens,
)
from t2mlab.text.pos import CATEGORY_NAMES, POS_DIM, POS_ENUMERATOR, VIP_LISTS, motion_category, pos_index, pos_onehot
from t2mlab.text.tagger import Tagger
from t2mlab.text.tokenize import SpacyTagger, alpha_tokens, get_tagger, surface_tokens
from t2mlab.text.vectors import (
    SPECIALS,
    WordVectors,
    default_cache_dir,
    load_glove_text,
    load_our_vab,
    load_vectors,
    ppmi_svd_vectors,
    read_data_pickle,
)

__all__ = [
    "CATEGORY_NAMES", "EncodedText", "MAX_TEXT_LEN", "POS_DIM", "POS_ENUMERATOR", "SPECIALS", "SpacyTagger",
    "Tagger", "VIP_LISTS", "WordVectors", "alpha_tokens", "collate_captions", "default_cache_dir", "describe_tokens",
    "describe_unknown", "encode_caption", "encode_text", "frame_tokens", "get_tagger", "load_glove_text", "load_our_vab", "load_vectors",
    "motion_category", "pos_index", "pos_onehot", "ppmi_svd_vectors", "read_data_pickle", "surface_tokens",
]
