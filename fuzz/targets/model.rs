//! Model files (`HistogramModel::from_bytes`): any bytes; a model that loads saves to bytes
//! that load back to the same model.

use activetouch_perception::HistogramModel;

pub fn run(data: &[u8]) {
    if let Ok(model) = HistogramModel::from_bytes(data) {
        let bytes = model.to_bytes().expect("a loaded model saves");
        let again = HistogramModel::from_bytes(&bytes).expect("a saved model loads");
        assert_eq!(again.to_bytes().expect("saves again"), bytes);
    }
}
