// The Parquet writer: columns in memory -> row groups -> column chunks -> pages.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <string>
#include <type_traits>
#include <unordered_map>
#include <utility>
#include <variant>
#include <vector>

#include "common/error.h"
#include "common/io.h"
#include "datasets/parquet/internal/codec.h"
#include "datasets/parquet/internal/rle.h"
#include "datasets/parquet/internal/thrift_io.h"
#include "datasets/parquet/parquet.h"

namespace idm::parquet {
namespace {

using internal::PageHeader;

constexpr char kWriter[] = "parquet writer";
constexpr int64_t kPageTargetBytes = 1 << 20;
constexpr int64_t kDictionaryLimitBytes = 1 << 20;  // Arrow's dictionary_pagesize_limit

using ValueStore = std::variant<std::vector<uint8_t>, std::vector<int32_t>, std::vector<int64_t>,
                                std::vector<float>, std::vector<double>, std::vector<std::string>>;

struct ColumnSpec {
  std::string name;
  Type type = Type::kBoolean;
  bool nullable = true;
  bool is_list = false;
  ValueStore values;
  std::vector<uint8_t> valid;  // flat: per row; list: per element
  std::vector<int64_t> offsets;
  std::vector<uint8_t> list_valid;
  int64_t rows = 0;

  int16_t max_def() const {
    if (is_list) return nullable ? 3 : 1;
    return nullable ? 1 : 0;
  }
  int16_t max_rep() const { return is_list ? 1 : 0; }
};

template <typename T>
constexpr Type TypeOf() {
  if constexpr (std::is_same_v<T, bool>) return Type::kBoolean;
  if constexpr (std::is_same_v<T, int32_t>) return Type::kInt32;
  if constexpr (std::is_same_v<T, int64_t>) return Type::kInt64;
  if constexpr (std::is_same_v<T, float>) return Type::kFloat;
  if constexpr (std::is_same_v<T, double>) return Type::kDouble;
  return Type::kByteArray;
}

template <typename T>
auto ToStore(std::vector<T> v) {
  if constexpr (std::is_same_v<T, bool>) {
    return std::vector<uint8_t>(v.begin(), v.end());
  } else {
    return v;
  }
}

void AppendLE32(std::string* out, uint32_t v) {
  for (int i = 0; i < 4; ++i) out->push_back(static_cast<char>((v >> (8 * i)) & 0xff));
}

// ---- Value encodings ----------------------------------------------------------------------------

template <typename P>
void EncodePlain(const P* v, size_t n, std::string* out) {
  if constexpr (std::is_same_v<P, std::string>) {
    for (size_t i = 0; i < n; ++i) {
      AppendLE32(out, static_cast<uint32_t>(v[i].size()));
      out->append(v[i]);
    }
  } else if constexpr (std::is_same_v<P, uint8_t>) {  // booleans, bit-packed LSB first
    const size_t old = out->size();
    out->resize(old + (n + 7) / 8, '\0');
    for (size_t i = 0; i < n; ++i) {
      if (v[i]) (*out)[old + i / 8] = static_cast<char>((*out)[old + i / 8] | (1 << (i % 8)));
    }
  } else {
    const size_t old = out->size();
    out->resize(old + n * sizeof(P));
    if (n) std::memcpy(out->data() + old, v, n * sizeof(P));
  }
}

/// The plain bytes of one value (statistics).
template <typename P>
std::string PlainValue(const P& v) {
  if constexpr (std::is_same_v<P, std::string>) {
    return v;
  } else {
    std::string out(sizeof(P), '\0');
    std::memcpy(out.data(), &v, sizeof(P));
    return out;
  }
}

template <typename P>
struct DictionaryKey {
  using type = std::conditional_t<std::is_same_v<P, std::string>, std::string, uint64_t>;
  static type Of(const P& v) {
    if constexpr (std::is_same_v<P, std::string>) {
      return v;
    } else {
      uint64_t k = 0;
      std::memcpy(&k, &v, sizeof(P));  // bit pattern: -0.0 and each NaN are entries of their own
      return k;
    }
  }
};

/// Min/max (NaN ignored; a zero minimum written as -0.0 and a zero maximum as +0.0, as the
/// format asks) and the null count.
template <typename P>
Statistics MakeStatistics(const P* v, size_t n, int64_t nulls) {
  Statistics s;
  s.null_count = nulls;
  bool any = false;
  P lo{}, hi{};
  for (size_t i = 0; i < n; ++i) {
    if constexpr (std::is_floating_point_v<P>) {
      if (std::isnan(v[i])) continue;
    }
    if (!any) {
      lo = hi = v[i];
      any = true;
    } else {
      if (v[i] < lo) lo = v[i];
      if (hi < v[i]) hi = v[i];
    }
  }
  if (!any) return s;
  if constexpr (std::is_floating_point_v<P>) {
    if (lo == 0) lo = -P{0};
    if (hi == 0) hi = P{0};
  }
  s.min_value = PlainValue(lo);
  s.max_value = PlainValue(hi);
  return s;
}

// ---- One column chunk ---------------------------------------------------------------------------

template <typename P>
class ChunkWriter {
 public:
  ChunkWriter(const WriterOptions& o, const ColumnSpec& c, const std::vector<P>& all, int64_t r0,
              int64_t r1)
      : o_(o), c_(c), all_(all), r0_(r0), r1_(r1) {}

  /// Appends the chunk's pages to out; returns its metadata.
  ColumnChunkMeta Write(std::string* out) {
    BuildLevels();
    ColumnChunkMeta m;
    m.type = c_.type;
    m.path_in_schema = {c_.name};
    if (c_.is_list) m.path_in_schema = {c_.name, "list", "element"};
    m.codec = static_cast<int32_t>(o_.codec);
    m.num_values = static_cast<int64_t>(num_levels_);
    bool dict = o_.dictionary && c_.type != Type::kBoolean;
    const bool rle_bool = o_.dictionary && c_.type == Type::kBoolean;
    if (dict) dict = BuildDictionary();
    bool first = true;
    auto put_page = [&](const PageHeader& h, const std::string& body) {
      const std::string header = internal::SerializePageHeader(h);
      const int64_t at = static_cast<int64_t>(out->size());
      if (h.type == internal::kDictionaryPage) {
        m.dictionary_page_offset = at;
      } else if (first) {
        m.data_page_offset = at;
        first = false;
      }
      out->append(header);
      out->append(body);
      m.total_uncompressed_size += static_cast<int64_t>(header.size()) + h.uncompressed_page_size;
      m.total_compressed_size += static_cast<int64_t>(header.size()) + h.compressed_page_size;
    };
    if (dict) {
      std::string plain;
      EncodePlain(dictionary_.data(), dictionary_.size(), &plain);
      const std::string body = Compress(plain);
      PageHeader h;
      h.type = internal::kDictionaryPage;
      h.uncompressed_page_size = static_cast<int32_t>(plain.size());
      h.compressed_page_size = static_cast<int32_t>(body.size());
      h.num_values = static_cast<int32_t>(dictionary_.size());
      h.encoding = static_cast<int32_t>(Encoding::kPlain);
      put_page(h, body);
    }
    const int32_t value_encoding =
        dict ? static_cast<int32_t>(Encoding::kRleDictionary)
             : static_cast<int32_t>(rle_bool ? Encoding::kRle : Encoding::kPlain);
    // Pages at row boundaries.
    const int64_t rows = r1_ - r0_;
    int64_t row = 0;
    while (row < rows || (rows == 0 && first)) {
      const int64_t end = PageEnd(row);
      const size_t l0 = row_level_[row], l1 = row_level_[end];
      const size_t v0 = row_value_[row], v1 = row_value_[end];
      std::string values;
      if (dict) {
        const int bw = std::max(1, internal::BitWidth(dictionary_.size() - 1));
        values.push_back(static_cast<char>(bw));
        values += internal::EncodeHybrid(indices_.data() + v0, v1 - v0, bw);
      } else if (rle_bool) {
        if constexpr (std::is_same_v<P, uint8_t>) {
          std::vector<uint32_t> bits(v1 - v0);
          for (size_t i = v0; i < v1; ++i) bits[i - v0] = values_[i] ? 1u : 0u;
          const std::string rle = internal::EncodeHybrid(bits.data(), bits.size(), 1);
          AppendLE32(&values, static_cast<uint32_t>(rle.size()));
          values += rle;
        }
      } else {
        EncodePlain(values_.data() + v0, v1 - v0, &values);
      }
      const std::string rep =
          c_.max_rep() > 0 ? internal::EncodeHybrid(rep_.data() + l0, l1 - l0, 1) : std::string();
      const std::string def =
          c_.max_def() > 0
              ? internal::EncodeHybrid(def_.data() + l0, l1 - l0, internal::BitWidth(c_.max_def()))
              : std::string();
      PageHeader h;
      h.num_values = static_cast<int32_t>(l1 - l0);
      h.encoding = value_encoding;
      std::string body;
      if (o_.data_page_version == 2) {
        h.type = internal::kDataPageV2;
        h.num_nulls = static_cast<int32_t>((l1 - l0) - (v1 - v0));
        h.num_rows = static_cast<int32_t>(end - row);
        h.repetition_levels_byte_length = static_cast<int32_t>(rep.size());
        h.definition_levels_byte_length = static_cast<int32_t>(def.size());
        body = rep + def + Compress(values);
        h.uncompressed_page_size = static_cast<int32_t>(rep.size() + def.size() + values.size());
      } else {
        h.type = internal::kDataPage;
        std::string plain;
        if (c_.max_rep() > 0) {
          AppendLE32(&plain, static_cast<uint32_t>(rep.size()));
          plain += rep;
        }
        if (c_.max_def() > 0) {
          AppendLE32(&plain, static_cast<uint32_t>(def.size()));
          plain += def;
        }
        plain += values;
        body = Compress(plain);
        h.uncompressed_page_size = static_cast<int32_t>(plain.size());
      }
      h.compressed_page_size = static_cast<int32_t>(body.size());
      put_page(h, body);
      row = end;
      if (rows == 0) break;
    }
    std::vector<int32_t> encodings;
    if (!rle_bool) encodings.push_back(static_cast<int32_t>(Encoding::kPlain));
    if (rle_bool || c_.max_def() > 0 || c_.max_rep() > 0) {
      encodings.push_back(static_cast<int32_t>(Encoding::kRle));
    }
    if (dict) encodings.push_back(static_cast<int32_t>(Encoding::kRleDictionary));
    m.encodings = encodings;
    m.file_offset = m.dictionary_page_offset ? *m.dictionary_page_offset : m.data_page_offset;
    if (o_.statistics) {
      int64_t nulls = 0;
      for (uint32_t d : def_) nulls += d < static_cast<uint32_t>(c_.max_def()) ? 1 : 0;
      m.statistics = MakeStatistics(values_.data(), values_.size(), nulls);
    }
    return m;
  }

 private:
  std::string Compress(const std::string& plain) const {
    return internal::Compress(o_.codec, o_.compression_level,
                              reinterpret_cast<const uint8_t*>(plain.data()), plain.size());
  }

  /// Levels and non-null values of rows [r0, r1), and where each row starts in them.
  void BuildLevels() {
    const int64_t rows = r1_ - r0_;
    row_level_.assign(static_cast<size_t>(rows) + 1, 0);
    row_value_.assign(static_cast<size_t>(rows) + 1, 0);
    const uint32_t max_def = static_cast<uint32_t>(c_.max_def());
    for (int64_t i = 0; i < rows; ++i) {
      const int64_t r = r0_ + i;
      if (!c_.is_list) {
        const bool ok = c_.valid.empty() || c_.valid[r];
        if (max_def > 0) def_.push_back(ok ? 1u : 0u);
        if (ok) values_.push_back(all_[r]);
      } else {
        const bool list_ok = c_.list_valid.empty() || c_.list_valid[r];
        const int64_t b = c_.offsets[r], e = c_.offsets[r + 1];
        if (!list_ok || b == e) {
          rep_.push_back(0);
          def_.push_back(!list_ok ? 0u : (c_.nullable ? 1u : 0u));
        }
        for (int64_t k = b; list_ok && k < e; ++k) {
          rep_.push_back(k == b ? 0u : 1u);
          const bool ok = c_.valid.empty() || c_.valid[k];
          def_.push_back(ok ? max_def : max_def - 1);
          if (ok) values_.push_back(all_[k]);
        }
      }
      row_level_[i + 1] = std::max(def_.size(), rep_.size());
      row_value_[i + 1] = values_.size();
    }
    num_levels_ = row_level_.back();
    if (max_def == 0 && !c_.is_list) num_levels_ = static_cast<size_t>(rows);
    if (max_def == 0 && !c_.is_list) {
      for (int64_t i = 0; i <= rows; ++i) row_level_[i] = static_cast<size_t>(i);
    }
  }

  /// The chunk's dictionary in first-seen order and each value's index; false (PLAIN pages
  /// instead) when its PLAIN page would pass kDictionaryLimitBytes, as Arrow falls back.
  bool BuildDictionary() {
    std::unordered_map<typename DictionaryKey<P>::type, uint32_t> index;
    indices_.reserve(values_.size());
    int64_t bytes = 0;
    for (const P& v : values_) {
      auto [it, added] =
          index.emplace(DictionaryKey<P>::Of(v), static_cast<uint32_t>(dictionary_.size()));
      if (added) {
        dictionary_.push_back(v);
        if constexpr (std::is_same_v<P, std::string>) {
          bytes += 4 + static_cast<int64_t>(v.size());
        } else {
          bytes += static_cast<int64_t>(sizeof(P));
        }
        if (bytes > kDictionaryLimitBytes) {
          dictionary_.clear();
          indices_.clear();
          return false;
        }
      }
      indices_.push_back(it->second);
    }
    return true;
  }

  /// The row after the last one of the page that starts at `row`.
  int64_t PageEnd(int64_t row) const {
    const int64_t rows = r1_ - r0_;
    if (o_.page_rows > 0) return std::min(rows, row + o_.page_rows);
    int64_t bytes = 0;
    int64_t end = row;
    while (end < rows && (end == row || bytes < kPageTargetBytes)) {
      const size_t v0 = row_value_[end], v1 = row_value_[end + 1];
      if constexpr (std::is_same_v<P, std::string>) {
        for (size_t k = v0; k < v1; ++k) bytes += 4 + static_cast<int64_t>(values_[k].size());
      } else {
        bytes += static_cast<int64_t>((v1 - v0) * sizeof(P));
      }
      bytes += static_cast<int64_t>(row_level_[end + 1] - row_level_[end]) / 4;  // levels, roughly
      ++end;
    }
    return end;
  }

  const WriterOptions& o_;
  const ColumnSpec& c_;
  const std::vector<P>& all_;
  int64_t r0_, r1_;
  std::vector<uint32_t> def_, rep_;
  std::vector<P> values_;
  std::vector<size_t> row_level_, row_value_;
  size_t num_levels_ = 0;
  std::vector<P> dictionary_;
  std::vector<uint32_t> indices_;
};

void AddSchema(const ColumnSpec& c, std::vector<SchemaElement>* schema) {
  const Repetition rep = c.nullable ? Repetition::kOptional : Repetition::kRequired;
  auto leaf = [&](const std::string& name) {
    SchemaElement e;
    e.name = name;
    e.type = c.type;
    e.repetition = rep;
    if (c.type == Type::kByteArray) {
      e.converted_type = kConvertedUtf8;
      e.logical_type = kLogicalString;
    }
    return e;
  };
  if (!c.is_list) {
    schema->push_back(leaf(c.name));
    return;
  }
  SchemaElement list;
  list.name = c.name;
  list.repetition = rep;
  list.num_children = 1;
  list.converted_type = kConvertedList;
  list.logical_type = kLogicalList;
  SchemaElement repeated;
  repeated.name = "list";
  repeated.repetition = Repetition::kRepeated;
  repeated.num_children = 1;
  schema->push_back(list);
  schema->push_back(repeated);
  schema->push_back(leaf("element"));
}

}  // namespace

struct Writer::Impl {
  WriterOptions options;
  std::vector<ColumnSpec> columns;
  std::vector<KeyValue> key_values;

  void CheckNew(const std::string& name, int64_t rows) const {
    const std::string field = "column '" + name + "'";
    if (name.empty()) ThrowInputError(kWriter, "column name", "a non-empty name", "\"\"");
    for (const ColumnSpec& c : columns) {
      if (c.name == name)
        ThrowInputError(kWriter, field, "a name not used before", "a second column of that name");
    }
    if (!columns.empty() && rows != columns.front().rows) {
      ThrowInputError(
          kWriter, field,
          std::to_string(columns.front().rows) + " rows (as column '" + columns.front().name + "')",
          std::to_string(rows));
    }
  }
};

Writer::Writer(WriterOptions options) : impl_(std::make_unique<Impl>()) {
  impl_->options = std::move(options);
}
Writer::Writer(Writer&&) noexcept = default;
Writer& Writer::operator=(Writer&&) noexcept = default;
Writer::~Writer() = default;

template <typename T>
void Writer::AddColumn(const std::string& name, std::vector<T> values, std::vector<uint8_t> valid,
                       bool nullable) {
  const std::string field = "column '" + name + "'";
  const int64_t rows = static_cast<int64_t>(values.size());
  impl_->CheckNew(name, rows);
  if (!valid.empty() && valid.size() != values.size()) {
    ThrowInputError(kWriter, field,
                    std::to_string(values.size()) + " validity flags (one per value)",
                    std::to_string(valid.size()));
  }
  if (!nullable && std::find(valid.begin(), valid.end(), uint8_t{0}) != valid.end()) {
    ThrowInputError(kWriter, field, "no nulls in a REQUIRED (nullable = false) column", "a null");
  }
  ColumnSpec c;
  c.name = name;
  c.type = TypeOf<T>();
  c.nullable = nullable;
  c.values = ToStore(std::move(values));
  c.valid = std::move(valid);
  c.rows = rows;
  impl_->columns.push_back(std::move(c));
}

template <typename T>
void Writer::AddListColumn(const std::string& name, std::vector<T> values,
                           std::vector<int64_t> offsets, std::vector<uint8_t> list_valid,
                           std::vector<uint8_t> value_valid, bool nullable) {
  const std::string field = "column '" + name + "'";
  if (offsets.empty() || offsets.front() != 0 ||
      offsets.back() != static_cast<int64_t>(values.size())) {
    ThrowInputError(
        kWriter, field,
        "offsets from 0 to " + std::to_string(values.size()) + " (num_rows + 1 entries)",
        offsets.empty()
            ? std::string("none")
            : std::to_string(offsets.front()) + " .. " + std::to_string(offsets.back()));
  }
  for (size_t r = 1; r < offsets.size(); ++r) {
    if (offsets[r] < offsets[r - 1]) {
      ThrowInputError(kWriter, field, "non-decreasing offsets",
                      std::to_string(offsets[r]) + " after " + std::to_string(offsets[r - 1]) +
                          " at row " + std::to_string(r));
    }
  }
  const int64_t rows = static_cast<int64_t>(offsets.size()) - 1;
  impl_->CheckNew(name, rows);
  if (!list_valid.empty() && static_cast<int64_t>(list_valid.size()) != rows) {
    ThrowInputError(kWriter, field, std::to_string(rows) + " list validity flags (one per row)",
                    std::to_string(list_valid.size()));
  }
  for (size_t r = 0; r < list_valid.size(); ++r) {
    if (!list_valid[r] && offsets[r + 1] != offsets[r]) {
      ThrowInputError(
          kWriter, field, "null lists without values",
          std::to_string(offsets[r + 1] - offsets[r]) + " values in null row " + std::to_string(r));
    }
  }
  if (!value_valid.empty() && value_valid.size() != values.size()) {
    ThrowInputError(kWriter, field, std::to_string(values.size()) + " element validity flags",
                    std::to_string(value_valid.size()));
  }
  if (!nullable &&
      (std::find(list_valid.begin(), list_valid.end(), uint8_t{0}) != list_valid.end() ||
       std::find(value_valid.begin(), value_valid.end(), uint8_t{0}) != value_valid.end())) {
    ThrowInputError(kWriter, field, "no nulls in a REQUIRED (nullable = false) list column",
                    "a null");
  }
  ColumnSpec c;
  c.name = name;
  c.type = TypeOf<T>();
  c.nullable = nullable;
  c.is_list = true;
  c.values = ToStore(std::move(values));
  c.valid = std::move(value_valid);
  c.offsets = std::move(offsets);
  c.list_valid = std::move(list_valid);
  c.rows = rows;
  impl_->columns.push_back(std::move(c));
}

void Writer::AddKeyValue(const std::string& key, const std::string& value) {
  impl_->key_values.push_back({key, value});
}

int64_t Writer::num_rows() const {
  return impl_->columns.empty() ? 0 : impl_->columns.front().rows;
}

std::string Writer::Serialize() const {
  const WriterOptions& o = impl_->options;
  if (o.codec != Codec::kUncompressed && o.codec != Codec::kSnappy && o.codec != Codec::kGzip &&
      o.codec != Codec::kZstd) {
    ThrowInputError(kWriter, "codec", "UNCOMPRESSED, SNAPPY, GZIP or ZSTD",
                    CodecName(static_cast<int32_t>(o.codec)));
  }
  if (o.data_page_version != 1 && o.data_page_version != 2) {
    ThrowInputError(kWriter, "data_page_version", "1 or 2", std::to_string(o.data_page_version));
  }
  if (o.row_group_rows < 0 || o.page_rows < 0) {
    ThrowInputError(kWriter, "row_group_rows / page_rows", ">= 0",
                    std::to_string(o.row_group_rows) + " / " + std::to_string(o.page_rows));
  }
  FileMetadata md;
  md.version = o.data_page_version == 2 ? 2 : 1;
  md.created_by = o.created_by;
  md.key_value_metadata = impl_->key_values;
  SchemaElement root;
  root.name = "schema";
  root.repetition = Repetition::kRequired;
  root.num_children = static_cast<int32_t>(impl_->columns.size());
  md.schema.push_back(root);
  for (const ColumnSpec& c : impl_->columns) AddSchema(c, &md.schema);
  const int64_t rows = num_rows();
  md.num_rows = rows;

  std::string out = "PAR1";
  const int64_t step = o.row_group_rows > 0 ? o.row_group_rows : std::max<int64_t>(rows, 1);
  for (int64_t r0 = 0; r0 < rows; r0 += step) {
    const int64_t r1 = std::min(rows, r0 + step);
    RowGroupMeta g;
    g.num_rows = r1 - r0;
    g.file_offset = static_cast<int64_t>(out.size());
    int64_t compressed = 0;
    for (const ColumnSpec& c : impl_->columns) {
      ColumnChunkMeta m = std::visit(
          [&](const auto& all) {
            using P = typename std::decay_t<decltype(all)>::value_type;
            return ChunkWriter<P>(o, c, all, r0, r1).Write(&out);
          },
          c.values);
      g.total_byte_size += m.total_uncompressed_size;
      compressed += m.total_compressed_size;
      g.columns.push_back(std::move(m));
    }
    g.total_compressed_size = compressed;
    md.row_groups.push_back(std::move(g));
  }
  const std::string footer = internal::SerializeFileMetadata(md, /*column_orders=*/true);
  out += footer;
  AppendLE32(&out, static_cast<uint32_t>(footer.size()));
  out += "PAR1";
  return out;
}

void Writer::Write(const std::string& path) const { WriteFileAtomic(path, Serialize()); }

#define IDM_PARQUET_ADD(T)                                                                     \
  template void Writer::AddColumn<T>(const std::string&, std::vector<T>, std::vector<uint8_t>, \
                                     bool);
IDM_PARQUET_ADD(bool)
IDM_PARQUET_ADD(int32_t)
IDM_PARQUET_ADD(int64_t)
IDM_PARQUET_ADD(float)
IDM_PARQUET_ADD(double)
IDM_PARQUET_ADD(std::string)
#undef IDM_PARQUET_ADD
#define IDM_PARQUET_ADD_LIST(T)                                                                    \
  template void Writer::AddListColumn<T>(const std::string&, std::vector<T>, std::vector<int64_t>, \
                                         std::vector<uint8_t>, std::vector<uint8_t>, bool);
IDM_PARQUET_ADD_LIST(bool)
IDM_PARQUET_ADD_LIST(int32_t)
IDM_PARQUET_ADD_LIST(int64_t)
IDM_PARQUET_ADD_LIST(float)
IDM_PARQUET_ADD_LIST(double)
IDM_PARQUET_ADD_LIST(std::string)
#undef IDM_PARQUET_ADD_LIST

}  // namespace idm::parquet
