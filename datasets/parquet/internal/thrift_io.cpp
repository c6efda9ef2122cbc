// parquet.thrift's structs through libthrift's TProtocol API, field by field (field ids from
// apache/parquet-format's parquet.thrift). Unknown fields are skipped by thrift's own skip();
// a field with the wrong wire type, a missing required field or a value outside its enum is
// Corrupt. Lengths and list sizes are bounded by the bytes at hand (string and container limits
// of the protocol, the transport's size), so a corrupt footer cannot make it allocate more than
// it holds.
#include "datasets/parquet/internal/thrift_io.h"

#include <algorithm>
#include <limits>
#include <memory>
#include <string>
#include <utility>

#include <thrift/TConfiguration.h>
#include <thrift/Thrift.h>
#include <thrift/protocol/TCompactProtocol.h>
#include <thrift/transport/TBufferTransports.h>

namespace idm::parquet::internal {
namespace {

using apache::thrift::TConfiguration;
using apache::thrift::protocol::TType;
using Transport = apache::thrift::transport::TMemoryBuffer;
using Protocol = apache::thrift::protocol::TCompactProtocolT<Transport>;
namespace tt = apache::thrift::protocol;

std::shared_ptr<TConfiguration> ReadConfig() {
  // The buffer bounds what is read; thrift's own message-size cap (100 MB) is not needed on top.
  // int{...}: copies of thrift's in-class constants (they have no out-of-line definition).
  return std::make_shared<TConfiguration>(std::numeric_limits<int>::max(),
                                          int{TConfiguration::DEFAULT_MAX_FRAME_SIZE},
                                          int{TConfiguration::DEFAULT_RECURSION_DEPTH});
}

const char* WireTypeName(TType t) {
  switch (t) {
    case tt::T_BOOL:
      return "bool";
    case tt::T_BYTE:
      return "byte";
    case tt::T_I16:
      return "i16";
    case tt::T_I32:
      return "i32";
    case tt::T_I64:
      return "i64";
    case tt::T_DOUBLE:
      return "double";
    case tt::T_STRING:
      return "binary";
    case tt::T_STRUCT:
      return "struct";
    case tt::T_MAP:
      return "map";
    case tt::T_SET:
      return "set";
    case tt::T_LIST:
      return "list";
    default:
      return "unknown";
  }
}

/// A protocol reading data[0, size) in place.
class ThriftReader {
 public:
  ThriftReader(const uint8_t* data, size_t size)
      : size_(static_cast<uint32_t>(std::min<size_t>(size, std::numeric_limits<int32_t>::max()))),
        buffer_(std::make_shared<Transport>(const_cast<uint8_t*>(data), size_, Transport::OBSERVE,
                                            ReadConfig())),
        protocol_(buffer_, static_cast<int32_t>(size_), static_cast<int32_t>(size_)) {}

  Protocol& p() { return protocol_; }
  size_t consumed() const { return size_ - buffer_->available_read(); }

 private:
  uint32_t size_;
  std::shared_ptr<Transport> buffer_;
  Protocol protocol_;
};

void Expect(TType found, TType expected, const char* st, int16_t id) {
  if (found != expected) {
    throw Corrupt(std::string(st) + " field " + std::to_string(id) + " has wire type " +
                  WireTypeName(found) + ", expected " + WireTypeName(expected));
  }
}

/// Reads one struct: on_field(id, type) for each field; it returns false to have it skipped.
template <typename F>
void ReadStruct(Protocol& p, F&& on_field) {
  std::string name;
  p.readStructBegin(name);
  for (;;) {
    TType type;
    int16_t id;
    p.readFieldBegin(name, type, id);
    if (type == tt::T_STOP) break;
    if (!on_field(id, type)) p.skip(type);
    p.readFieldEnd();
  }
  p.readStructEnd();
}

/// Reads a list<elem>, calling each() per element.
template <typename F>
void ReadList(Protocol& p, TType elem, const char* st, int16_t id, F&& each) {
  TType type;
  uint32_t n = 0;
  p.readListBegin(type, n);
  if (n > 0 && type != elem) {
    throw Corrupt(std::string(st) + " field " + std::to_string(id) + " is a list of " +
                  WireTypeName(type) + ", expected " + WireTypeName(elem));
  }
  for (uint32_t i = 0; i < n; ++i) each();
  p.readListEnd();
}

int32_t I32(Protocol& p) {
  int32_t v = 0;
  p.readI32(v);
  return v;
}
int64_t I64(Protocol& p) {
  int64_t v = 0;
  p.readI64(v);
  return v;
}
std::string Binary(Protocol& p) {
  std::string v;
  p.readBinary(v);
  return v;
}

void Require(bool present, const char* st, const char* field) {
  if (!present) throw Corrupt(std::string(st) + "." + field + " (required) is missing");
}

// ---- Reading ------------------------------------------------------------------------------------

Statistics ReadStatistics(Protocol& p) {
  Statistics s;
  std::optional<std::string> legacy_min, legacy_max;
  ReadStruct(p, [&](int16_t id, TType t) {
    switch (id) {
      case 1:
        Expect(t, tt::T_STRING, "Statistics", id);
        legacy_max = Binary(p);
        return true;
      case 2:
        Expect(t, tt::T_STRING, "Statistics", id);
        legacy_min = Binary(p);
        return true;
      case 3:
        Expect(t, tt::T_I64, "Statistics", id);
        s.null_count = I64(p);
        return true;
      case 5:
        Expect(t, tt::T_STRING, "Statistics", id);
        s.max_value = Binary(p);
        return true;
      case 6:
        Expect(t, tt::T_STRING, "Statistics", id);
        s.min_value = Binary(p);
        return true;
      default:
        return false;
    }
  });
  // The deprecated min/max (signed byte order for strings) only stand in for numbers' values.
  if (!s.min_value && !s.max_value) {
    s.min_value = std::move(legacy_min);
    s.max_value = std::move(legacy_max);
  }
  return s;
}

KeyValue ReadKeyValue(Protocol& p) {
  KeyValue kv;
  bool has_key = false;
  ReadStruct(p, [&](int16_t id, TType t) {
    if (id == 1) {
      Expect(t, tt::T_STRING, "KeyValue", id);
      kv.key = Binary(p);
      has_key = true;
      return true;
    }
    if (id == 2) {
      Expect(t, tt::T_STRING, "KeyValue", id);
      kv.value = Binary(p);
      return true;
    }
    return false;
  });
  Require(has_key, "KeyValue", "key");
  return kv;
}

SchemaElement ReadSchemaElement(Protocol& p) {
  SchemaElement e;
  bool has_name = false;
  ReadStruct(p, [&](int16_t id, TType t) {
    switch (id) {
      case 1: {
        Expect(t, tt::T_I32, "SchemaElement", id);
        const int32_t v = I32(p);
        if (v < 0 || v > 7)
          throw Corrupt("SchemaElement.type " + std::to_string(v) + " is no parquet type");
        e.type = static_cast<Type>(v);
        return true;
      }
      case 2:
        Expect(t, tt::T_I32, "SchemaElement", id);
        e.type_length = I32(p);
        return true;
      case 3: {
        Expect(t, tt::T_I32, "SchemaElement", id);
        const int32_t v = I32(p);
        if (v < 0 || v > 2) {
          throw Corrupt("SchemaElement.repetition_type " + std::to_string(v) +
                        " is none of REQUIRED, OPTIONAL, REPEATED");
        }
        e.repetition = static_cast<Repetition>(v);
        return true;
      }
      case 4:
        Expect(t, tt::T_STRING, "SchemaElement", id);
        e.name = Binary(p);
        has_name = true;
        return true;
      case 5:
        Expect(t, tt::T_I32, "SchemaElement", id);
        e.num_children = I32(p);
        return true;
      case 6:
        Expect(t, tt::T_I32, "SchemaElement", id);
        e.converted_type = I32(p);
        return true;
      case 10: {
        Expect(t, tt::T_STRUCT, "SchemaElement", id);
        // LogicalType is a union: the id of its one set member says which type it is.
        ReadStruct(p, [&](int16_t member, TType) {
          e.logical_type = member;
          return false;
        });
        return true;
      }
      default:
        return false;
    }
  });
  Require(has_name, "SchemaElement", "name");
  return e;
}

ColumnChunkMeta ReadColumnMetaData(Protocol& p) {
  ColumnChunkMeta c;
  unsigned seen = 0;
  ReadStruct(p, [&](int16_t id, TType t) {
    const char* st = "ColumnMetaData";
    switch (id) {
      case 1: {
        Expect(t, tt::T_I32, st, id);
        const int32_t v = I32(p);
        if (v < 0 || v > 7)
          throw Corrupt("ColumnMetaData.type " + std::to_string(v) + " is no parquet type");
        c.type = static_cast<Type>(v);
        seen |= 1u;
        return true;
      }
      case 2:
        Expect(t, tt::T_LIST, st, id);
        ReadList(p, tt::T_I32, st, id, [&] { c.encodings.push_back(I32(p)); });
        seen |= 2u;
        return true;
      case 3:
        Expect(t, tt::T_LIST, st, id);
        ReadList(p, tt::T_STRING, st, id, [&] { c.path_in_schema.push_back(Binary(p)); });
        seen |= 4u;
        return true;
      case 4:
        Expect(t, tt::T_I32, st, id);
        c.codec = I32(p);
        seen |= 8u;
        return true;
      case 5:
        Expect(t, tt::T_I64, st, id);
        c.num_values = I64(p);
        seen |= 16u;
        return true;
      case 6:
        Expect(t, tt::T_I64, st, id);
        c.total_uncompressed_size = I64(p);
        return true;
      case 7:
        Expect(t, tt::T_I64, st, id);
        c.total_compressed_size = I64(p);
        seen |= 32u;
        return true;
      case 9:
        Expect(t, tt::T_I64, st, id);
        c.data_page_offset = I64(p);
        seen |= 64u;
        return true;
      case 11:
        Expect(t, tt::T_I64, st, id);
        c.dictionary_page_offset = I64(p);
        return true;
      case 12:
        Expect(t, tt::T_STRUCT, st, id);
        c.statistics = ReadStatistics(p);
        return true;
      default:
        return false;
    }
  });
  Require(seen & 1u, "ColumnMetaData", "type");
  Require(seen & 2u, "ColumnMetaData", "encodings");
  Require(seen & 4u, "ColumnMetaData", "path_in_schema");
  Require(seen & 8u, "ColumnMetaData", "codec");
  Require(seen & 16u, "ColumnMetaData", "num_values");
  Require(seen & 32u, "ColumnMetaData", "total_compressed_size");
  Require(seen & 64u, "ColumnMetaData", "data_page_offset");
  return c;
}

ColumnChunkMeta ReadColumnChunk(Protocol& p) {
  ColumnChunkMeta c;
  bool has_meta = false;
  std::string file_path;
  int64_t file_offset = 0;
  bool encrypted = false;
  ReadStruct(p, [&](int16_t id, TType t) {
    switch (id) {
      case 1:
        Expect(t, tt::T_STRING, "ColumnChunk", id);
        file_path = Binary(p);
        return true;
      case 2:
        Expect(t, tt::T_I64, "ColumnChunk", id);
        file_offset = I64(p);
        return true;
      case 3:
        Expect(t, tt::T_STRUCT, "ColumnChunk", id);
        c = ReadColumnMetaData(p);
        has_meta = true;
        return true;
      case 8:
      case 9:
        encrypted = true;
        return false;
      default:
        return false;
    }
  });
  if (encrypted && !has_meta)
    throw Corrupt("ColumnChunk: encrypted column metadata is not supported");
  Require(has_meta, "ColumnChunk", "meta_data");
  c.file_path = std::move(file_path);
  c.file_offset = file_offset;
  return c;
}

RowGroupMeta ReadRowGroup(Protocol& p) {
  RowGroupMeta g;
  unsigned seen = 0;
  ReadStruct(p, [&](int16_t id, TType t) {
    switch (id) {
      case 1:
        Expect(t, tt::T_LIST, "RowGroup", id);
        ReadList(p, tt::T_STRUCT, "RowGroup", id, [&] { g.columns.push_back(ReadColumnChunk(p)); });
        seen |= 1u;
        return true;
      case 2:
        Expect(t, tt::T_I64, "RowGroup", id);
        g.total_byte_size = I64(p);
        return true;
      case 3:
        Expect(t, tt::T_I64, "RowGroup", id);
        g.num_rows = I64(p);
        seen |= 2u;
        return true;
      case 5:
        Expect(t, tt::T_I64, "RowGroup", id);
        g.file_offset = I64(p);
        return true;
      case 6:
        Expect(t, tt::T_I64, "RowGroup", id);
        g.total_compressed_size = I64(p);
        return true;
      default:
        return false;
    }
  });
  Require(seen & 1u, "RowGroup", "columns");
  Require(seen & 2u, "RowGroup", "num_rows");
  return g;
}

// ---- Writing ------------------------------------------------------------------------------------

class ThriftWriter {
 public:
  ThriftWriter() : buffer_(std::make_shared<Transport>()), protocol_(buffer_) {}
  Protocol& p() { return protocol_; }
  std::string Bytes() { return buffer_->getBufferAsString(); }

  void I32(int16_t id, int32_t v) {
    protocol_.writeFieldBegin("", tt::T_I32, id);
    protocol_.writeI32(v);
    protocol_.writeFieldEnd();
  }
  void I16(int16_t id, int16_t v) {
    protocol_.writeFieldBegin("", tt::T_I16, id);
    protocol_.writeI16(v);
    protocol_.writeFieldEnd();
  }
  void I64(int16_t id, int64_t v) {
    protocol_.writeFieldBegin("", tt::T_I64, id);
    protocol_.writeI64(v);
    protocol_.writeFieldEnd();
  }
  void Bool(int16_t id, bool v) {
    protocol_.writeFieldBegin("", tt::T_BOOL, id);
    protocol_.writeBool(v);
    protocol_.writeFieldEnd();
  }
  void Binary(int16_t id, const std::string& v) {
    protocol_.writeFieldBegin("", tt::T_STRING, id);
    protocol_.writeBinary(v);
    protocol_.writeFieldEnd();
  }
  /// A struct-valued field: body() writes its fields.
  template <typename F>
  void Struct(int16_t id, F&& body) {
    protocol_.writeFieldBegin("", tt::T_STRUCT, id);
    BareStruct(body);
    protocol_.writeFieldEnd();
  }
  template <typename F>
  void BareStruct(F&& body) {
    protocol_.writeStructBegin("");
    body();
    protocol_.writeFieldStop();
    protocol_.writeStructEnd();
  }
  /// A list field of n elements of type elem; each(i) writes element i.
  template <typename F>
  void List(int16_t id, TType elem, size_t n, F&& each) {
    protocol_.writeFieldBegin("", tt::T_LIST, id);
    protocol_.writeListBegin(elem, static_cast<uint32_t>(n));
    for (size_t i = 0; i < n; ++i) each(i);
    protocol_.writeListEnd();
    protocol_.writeFieldEnd();
  }

 private:
  std::shared_ptr<Transport> buffer_;
  Protocol protocol_;
};

void WriteStatistics(ThriftWriter& w, const Statistics& s) {
  if (s.null_count) w.I64(3, *s.null_count);
  if (s.max_value) w.Binary(5, *s.max_value);
  if (s.min_value) w.Binary(6, *s.min_value);
}

void WriteColumnChunk(ThriftWriter& w, const ColumnChunkMeta& c) {
  w.BareStruct([&] {
    w.I64(2, c.file_offset);
    w.Struct(3, [&] {
      w.I32(1, static_cast<int32_t>(c.type));
      w.List(2, tt::T_I32, c.encodings.size(), [&](size_t i) { w.p().writeI32(c.encodings[i]); });
      w.List(3, tt::T_STRING, c.path_in_schema.size(),
             [&](size_t i) { w.p().writeBinary(c.path_in_schema[i]); });
      w.I32(4, c.codec);
      w.I64(5, c.num_values);
      w.I64(6, c.total_uncompressed_size);
      w.I64(7, c.total_compressed_size);
      w.I64(9, c.data_page_offset);
      if (c.dictionary_page_offset) w.I64(11, *c.dictionary_page_offset);
      const Statistics& s = c.statistics;
      if (s.null_count || s.min_value || s.max_value) w.Struct(12, [&] { WriteStatistics(w, s); });
    });
  });
}

}  // namespace

FileMetadata ParseFileMetadata(const uint8_t* data, size_t size) {
  ThriftReader r(data, size);
  Protocol& p = r.p();
  FileMetadata md;
  unsigned seen = 0;
  try {
    ReadStruct(p, [&](int16_t id, TType t) {
      switch (id) {
        case 1:
          Expect(t, tt::T_I32, "FileMetaData", id);
          md.version = I32(p);
          seen |= 1u;
          return true;
        case 2:
          Expect(t, tt::T_LIST, "FileMetaData", id);
          ReadList(p, tt::T_STRUCT, "FileMetaData", id,
                   [&] { md.schema.push_back(ReadSchemaElement(p)); });
          seen |= 2u;
          return true;
        case 3:
          Expect(t, tt::T_I64, "FileMetaData", id);
          md.num_rows = I64(p);
          seen |= 4u;
          return true;
        case 4:
          Expect(t, tt::T_LIST, "FileMetaData", id);
          ReadList(p, tt::T_STRUCT, "FileMetaData", id,
                   [&] { md.row_groups.push_back(ReadRowGroup(p)); });
          seen |= 8u;
          return true;
        case 5:
          Expect(t, tt::T_LIST, "FileMetaData", id);
          ReadList(p, tt::T_STRUCT, "FileMetaData", id,
                   [&] { md.key_value_metadata.push_back(ReadKeyValue(p)); });
          return true;
        case 6:
          Expect(t, tt::T_STRING, "FileMetaData", id);
          md.created_by = Binary(p);
          return true;
        case 8:
          throw Corrupt("FileMetaData.encryption_algorithm: encrypted files are not supported");
        default:
          return false;
      }
    });
  } catch (const apache::thrift::TException& e) {
    throw Corrupt(std::string("thrift: ") + e.what());
  }
  Require(seen & 1u, "FileMetaData", "version");
  Require(seen & 2u, "FileMetaData", "schema");
  Require(seen & 4u, "FileMetaData", "num_rows");
  Require(seen & 8u, "FileMetaData", "row_groups");
  return md;
}

size_t ParsePageHeader(const uint8_t* data, size_t size, PageHeader* header) {
  ThriftReader r(data, size);
  Protocol& p = r.p();
  PageHeader h;
  unsigned seen = 0;
  try {
    ReadStruct(p, [&](int16_t id, TType t) {
      switch (id) {
        case 1:
          Expect(t, tt::T_I32, "PageHeader", id);
          h.type = I32(p);
          seen |= 1u;
          return true;
        case 2:
          Expect(t, tt::T_I32, "PageHeader", id);
          h.uncompressed_page_size = I32(p);
          seen |= 2u;
          return true;
        case 3:
          Expect(t, tt::T_I32, "PageHeader", id);
          h.compressed_page_size = I32(p);
          seen |= 4u;
          return true;
        case 5:
          Expect(t, tt::T_STRUCT, "PageHeader", id);
          if (h.type != kDataPage) return false;
          h.has_sub_header = true;
          ReadStruct(p, [&](int16_t f, TType ft) {
            const char* st = "DataPageHeader";
            switch (f) {
              case 1:
                Expect(ft, tt::T_I32, st, f);
                h.num_values = I32(p);
                return true;
              case 2:
                Expect(ft, tt::T_I32, st, f);
                h.encoding = I32(p);
                return true;
              case 3:
                Expect(ft, tt::T_I32, st, f);
                h.definition_level_encoding = I32(p);
                return true;
              case 4:
                Expect(ft, tt::T_I32, st, f);
                h.repetition_level_encoding = I32(p);
                return true;
              default:
                return false;
            }
          });
          return true;
        case 7:
          Expect(t, tt::T_STRUCT, "PageHeader", id);
          if (h.type != kDictionaryPage) return false;
          h.has_sub_header = true;
          ReadStruct(p, [&](int16_t f, TType ft) {
            const char* st = "DictionaryPageHeader";
            switch (f) {
              case 1:
                Expect(ft, tt::T_I32, st, f);
                h.num_values = I32(p);
                return true;
              case 2:
                Expect(ft, tt::T_I32, st, f);
                h.encoding = I32(p);
                return true;
              default:
                return false;
            }
          });
          return true;
        case 8:
          Expect(t, tt::T_STRUCT, "PageHeader", id);
          if (h.type != kDataPageV2) return false;
          h.has_sub_header = true;
          ReadStruct(p, [&](int16_t f, TType ft) {
            const char* st = "DataPageHeaderV2";
            switch (f) {
              case 1:
                Expect(ft, tt::T_I32, st, f);
                h.num_values = I32(p);
                return true;
              case 2:
                Expect(ft, tt::T_I32, st, f);
                h.num_nulls = I32(p);
                return true;
              case 3:
                Expect(ft, tt::T_I32, st, f);
                h.num_rows = I32(p);
                return true;
              case 4:
                Expect(ft, tt::T_I32, st, f);
                h.encoding = I32(p);
                return true;
              case 5:
                Expect(ft, tt::T_I32, st, f);
                h.definition_levels_byte_length = I32(p);
                return true;
              case 6:
                Expect(ft, tt::T_I32, st, f);
                h.repetition_levels_byte_length = I32(p);
                return true;
              case 7: {
                Expect(ft, tt::T_BOOL, st, f);
                bool v = true;
                p.readBool(v);
                h.is_compressed = v;
                return true;
              }
              default:
                return false;
            }
          });
          return true;
        default:
          return false;
      }
    });
  } catch (const apache::thrift::TException& e) {
    throw Corrupt(std::string("thrift: ") + e.what());
  }
  Require(seen & 1u, "PageHeader", "type");
  Require(seen & 2u, "PageHeader", "uncompressed_page_size");
  Require(seen & 4u, "PageHeader", "compressed_page_size");
  *header = h;
  return r.consumed();
}

std::string SerializeFileMetadata(const FileMetadata& md, bool column_orders) {
  ThriftWriter w;
  size_t leaves = 0;
  w.BareStruct([&] {
    w.I32(1, md.version);
    w.List(2, tt::T_STRUCT, md.schema.size(), [&](size_t i) {
      const SchemaElement& e = md.schema[i];
      if (e.type) ++leaves;
      w.BareStruct([&] {
        if (e.type) w.I32(1, static_cast<int32_t>(*e.type));
        if (e.type == Type::kFixedLenByteArray) w.I32(2, e.type_length);
        if (e.repetition) w.I32(3, static_cast<int32_t>(*e.repetition));
        w.Binary(4, e.name);
        if (!e.type) w.I32(5, e.num_children);
        if (e.converted_type) w.I32(6, *e.converted_type);
        if (e.logical_type > 0) {
          w.Struct(10, [&] { w.Struct(static_cast<int16_t>(e.logical_type), [] {}); });
        }
      });
    });
    w.I64(3, md.num_rows);
    w.List(4, tt::T_STRUCT, md.row_groups.size(), [&](size_t i) {
      const RowGroupMeta& g = md.row_groups[i];
      w.BareStruct([&] {
        w.List(1, tt::T_STRUCT, g.columns.size(),
               [&](size_t c) { WriteColumnChunk(w, g.columns[c]); });
        w.I64(2, g.total_byte_size);
        w.I64(3, g.num_rows);
        if (g.file_offset) w.I64(5, *g.file_offset);
        if (g.total_compressed_size) w.I64(6, *g.total_compressed_size);
        if (i <= static_cast<size_t>(std::numeric_limits<int16_t>::max())) {
          w.I16(7, static_cast<int16_t>(i));
        }
      });
    });
    if (!md.key_value_metadata.empty()) {
      w.List(5, tt::T_STRUCT, md.key_value_metadata.size(), [&](size_t i) {
        const KeyValue& kv = md.key_value_metadata[i];
        w.BareStruct([&] {
          w.Binary(1, kv.key);
          if (kv.value) w.Binary(2, *kv.value);
        });
      });
    }
    if (!md.created_by.empty()) w.Binary(6, md.created_by);
    if (column_orders) {
      // ColumnOrder union, member 1 TYPE_ORDER: min/max follow the type's own order.
      w.List(7, tt::T_STRUCT, leaves, [&](size_t) { w.BareStruct([&] { w.Struct(1, [] {}); }); });
    }
  });
  return w.Bytes();
}

std::string SerializePageHeader(const PageHeader& h) {
  ThriftWriter w;
  w.BareStruct([&] {
    w.I32(1, h.type);
    w.I32(2, h.uncompressed_page_size);
    w.I32(3, h.compressed_page_size);
    if (h.type == kDataPage) {
      w.Struct(5, [&] {
        w.I32(1, h.num_values);
        w.I32(2, h.encoding);
        w.I32(3, h.definition_level_encoding);
        w.I32(4, h.repetition_level_encoding);
      });
    } else if (h.type == kDictionaryPage) {
      w.Struct(7, [&] {
        w.I32(1, h.num_values);
        w.I32(2, h.encoding);
      });
    } else if (h.type == kDataPageV2) {
      w.Struct(8, [&] {
        w.I32(1, h.num_values);
        w.I32(2, h.num_nulls);
        w.I32(3, h.num_rows);
        w.I32(4, h.encoding);
        w.I32(5, h.definition_levels_byte_length);
        w.I32(6, h.repetition_levels_byte_length);
        if (!h.is_compressed) w.Bool(7, false);
      });
    }
  });
  return w.Bytes();
}

}  // namespace idm::parquet::internal
